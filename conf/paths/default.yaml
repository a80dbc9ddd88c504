# Where things live. The entry points set XVIEW_ROOT to the folder you run them from
# unless you set it yourself; elsewhere (compose API) paths are relative to the cwd.
# (No ${hydra:...} here: a multirun resolves its sweep folder before HydraConfig exists.)
root_dir: ${oc.env:XVIEW_ROOT,.}
data_dir: ${paths.root_dir}/data
log_dir: ${paths.root_dir}/outputs
output_dir: ${hydra:runtime.output_dir}
