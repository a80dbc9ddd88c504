# Flight generation over a generated dataset's test city:
#   python -m xview.sim.flight dataset=<demo|cpu|paper> flight=<paper|demo>
# Writes ${paths.data_dir}/${dataset.name}/flights/${flight.name}/ (docs/DATASET.md).
defaults:
  - paths: default
  - hydra: default
  - dataset: demo
  - flight: paper
  - _self_

task_name: generate_flight
num_workers: 2
progress: true
render_engine: numba       # numba (compiled kernels) | numpy (the reference they are tested against; ~4-11x slower)
