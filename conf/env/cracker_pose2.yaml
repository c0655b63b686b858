name: cracker_pose2
task: cracker_pose2
