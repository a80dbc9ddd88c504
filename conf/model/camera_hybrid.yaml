# The paper's camera-hybrid network (§III-B, DESIGN §4).
_target_: xview.models.camera.CameraHybrid
_convert_: all             # plain lists and dicts in checkpoints' hparams
optimizer:                # the rest comes from the optimizer group (conf/optimizer/)
  lr: 3.0e-5               # §III-B
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 4             # §III-B: x0.7 every 4 epochs
  gamma: 0.7
alpha: 30.0                # §III-B loss weights
beta: 1.0
gamma: 0.5
num_cells: 64              # §III-B: 64 cells of 50 m over [-200, 200]^2 m; a perfect square >= 4
xy_estimate: argmax        # §III-B: the arg-max cell centre; or expectation
heading_loss: wrapped      # DESIGN §4; plain = the paper's unwrapped L1
freeze_trunk_epochs: 2     # §III-B: heads alone first, then fine-tune everything
hidden: [1024]             # FC stack widths (not stated in the paper)
dropout: 0.5
pretrained: null           # path of alexnet_places365.pth.tar (§III); null = random init
image_size: ${data.image_size}
channels_last: false
