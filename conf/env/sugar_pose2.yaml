name: sugar_pose2
task: sugar_pose2
