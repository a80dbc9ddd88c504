# The camera-regression baseline (Melekhov et al. 2017; paper §IV-A).
_target_: xview.models.camera.CameraRegression
optimizer:
  _target_: torch.optim.SGD
  _partial_: true
  lr: 3.0e-5               # trained like the hybrid (§IV-A)
  momentum: 0.9
  weight_decay: 0.0
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 4
  gamma: 0.7
beta: 1.0
gamma: 0.5
heading_loss: wrapped
pretrained: null
image_size: ${data.image_size}
channels_last: false
