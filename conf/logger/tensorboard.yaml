name: tensorboard
tensorboard: true
progress_bar: true
