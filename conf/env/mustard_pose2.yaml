name: mustard_pose2
task: mustard_pose2
