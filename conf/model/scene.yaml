# The scene-localization network (§III-A, DESIGN §4).
_target_: xview.models.scene.SceneModel
_convert_: all             # plain lists and dicts in checkpoints' hparams
optimizer:                # the rest comes from the optimizer group (conf/optimizer/)
  lr: 1.0e-5               # §III-A
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 4             # §III-A: x0.7 every 4 epochs
  gamma: 0.7
margin: 100.0              # §III-A: contrastive margin m
pretrained: null           # path of alexnet_places365.pth.tar (§III-A); null = random init
dropout: 0.5
channels_last: false
