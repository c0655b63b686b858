name: bleach_upper_middle
task: bleach_upper_middle
