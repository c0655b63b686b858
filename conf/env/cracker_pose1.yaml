name: cracker_pose1
task: cracker_pose1
