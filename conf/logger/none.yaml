name: none
tensorboard: false
progress_bar: false
