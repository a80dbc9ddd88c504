# The scene-localization network (§III-A, SPEC §4).
_target_: xview.models.scene.SceneModel
optimizer:
  _target_: torch.optim.SGD
  _partial_: true
  lr: 1.0e-5               # §III-A
  momentum: 0.9            # not stated in the paper
  weight_decay: 0.0
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 4             # §III-A: x0.7 every 4 epochs
  gamma: 0.7
margin: 100.0              # §III-A: contrastive margin m
pretrained: null           # path of alexnet_places365.pth.tar (§III-A); null = random init
dropout: 0.5
channels_last: false
