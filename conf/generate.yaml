# Dataset generation: python -m xview.sim.generate dataset=<demo|cpu|paper> [overrides]
# Writes ${paths.data_dir}/${dataset.name}/ in the format of docs/DATASET.md.
defaults:
  - paths: default
  - hydra: default
  - dataset: demo
  - _self_

task_name: generate
# Run-time only (do not change what is generated; a resumed run may change them):
num_workers: 2
progress: true
render_engine: numba       # numba (compiled kernels) | numpy (the reference they are tested against; ~4-11x slower)
