# cpu_jitter25 filmed as dataset=cpu_film is (render.supersample=4): the off-centre val set of the cpu_film networks.
#   python -m xview.sim.generate dataset=cpu_film_jitter25
defaults:
  - cpu_jitter25
  - _self_
name: cpu_film_jitter25
render:
  supersample: 4
