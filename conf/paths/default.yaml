# Where things live. XVIEW_ROOT overrides the project root (default: where you run from).
root_dir: ${oc.env:XVIEW_ROOT,${hydra:runtime.cwd}}
data_dir: ${paths.root_dir}/data
log_dir: ${paths.root_dir}/outputs
output_dir: ${hydra:runtime.output_dir}
