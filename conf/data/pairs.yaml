# Pairs of any dataset in the format of docs/DATASET.md (xview.data.datamodule.PairDataModule).
_target_: xview.data.datamodule.PairDataModule
_convert_: all
data_dir: ${paths.data_dir}/${dataset.name}
generate: ${dataset}       # made by prepare_data when missing; null to require an existing dataset
image_size: 224            # paper §III: 224-px inputs
batch_size: 64             # paper §III-B (camera); scene: UAV images per batch, x2 pairs (64 + 64 = 128, §III-A)
num_workers: 2
rotations: all4            # paper §II: every training pair with all four satellite rotations (~27K -> ~108K)
mean: [0.485, 0.456, 0.406]
std: [0.229, 0.224, 0.225]
min_negative_distance_m: 100.0   # paper §III-A: non-matching satellite images >= 100 m away
pin_memory: false
seed: ${seed}
cache: false               # true: decode every image once into RAM (6000 pairs at 128 px: ~0.6 GB) instead of at every access
sat_jitter_m: 0.0          # training crops re-cut off their look point by up to this (DESIGN §2; 0 = the paper's centred crops)
sat_jitter_fraction: 1.0   # share of training accesses that are jittered
mirror: 0.0                # camera training pairs: probability of mirroring both images left to right, labels with them (r_x, heading; 0 = the paper)
photometric: {}            # training UAV images: an appearance drawn afresh at every access, the keys of dataset.appearance
                           #   (xview/sim/appearance.py); {} = off (the paper)
normalize: dataset         # dataset: every image by mean and std above (the paper); image: each by its own per-channel mean and std
                           #   (beyond the paper: a capture's white balance, brightness and contrast no longer reach the network)
