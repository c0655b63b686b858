name: bleach_lying
task: bleach_lying
