# @package model.optimizer
# Mini-batch SGD (paper §III); the learning rate is the model's (model.optimizer.lr).
_target_: torch.optim.SGD
_partial_: true
momentum: 0.9              # not stated in the paper
weight_decay: 0.0
