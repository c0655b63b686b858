name: mustard_pose1
task: mustard_pose1
