name: sugar_pose1
task: sugar_pose1
