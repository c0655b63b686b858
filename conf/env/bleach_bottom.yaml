name: bleach_bottom
task: bleach_bottom
