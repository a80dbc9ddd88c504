# The camera-regression baseline (Melekhov et al. 2017; paper §IV-A).
_target_: xview.models.camera.CameraRegression
_convert_: all             # plain lists and dicts in checkpoints' hparams
optimizer:                # the rest comes from the optimizer group (conf/optimizer/)
  lr: 3.0e-5               # trained like the hybrid (§IV-A)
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
