name: bleach_pose1
task: bleach_pose1
