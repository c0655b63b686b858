name: bleach_pose2
task: bleach_pose2
