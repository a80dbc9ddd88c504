# @package model.optimizer
# AdamW: converges in far fewer epochs from random init (the cpu_ and demo_ recipes).
_target_: torch.optim.AdamW
_partial_: true
weight_decay: 1.0e-4
