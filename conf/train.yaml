# Training: python train.py [experiment=<demo|cpu|paper>_<model>] [overrides]
# compose -> instantiate -> fit -> test on the best checkpoint -> return the optimised metric.
defaults:
  - _self_                 # first: experiment, hparams_search and debug files override these values
  - paths: default
  - hydra: default
  - dataset: demo          # the dataset preset; prepare_data generates it when data.data_dir lacks it
  - data: pairs
  - optimizer: sgd
  - model: camera_hybrid
  - trainer: cpu
  - logger: tensorboard
  - callbacks: default
  - debug: null
  - experiment: null
  - hparams_search: null

task_name: train
tags: [dev]
seed: 42
train: true
test: true                 # test on the best checkpoint after training (unseen cities)
ckpt_path: null            # "last" (this run folder's last.ckpt) or a checkpoint path: resume
optimized_metric: null     # null: the model's own (camera: val/horizontal_m_mean, scene: val/auroc)
optimized_mode: null       # min | max; null: the model's own
bf16_fallback: true        # bf16 precision on a CPU without bf16 instructions (AMX, AVX512-BF16) runs as 32-true: emulated bf16 is
                           #   ~9x slower there (xview/training/precision.py)
