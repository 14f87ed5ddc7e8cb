# The shipped segmenter taught the robot's 4:3 camera too (issue 18): at 640x480 the network,
# trained on square 128x128 frames, sees each frame squeezed to 128x128 (the 62.7-degree
# vertical field in rows that held 79 degrees), and its val mIoU falls from 0.84 to 0.76. Its
# weights (the export of configs/segmenter_agent_views_long.yaml's run, sha256 ba272d4e... at
# 3122b54: `init_from`), its network and augmentations, a fresh AdamW and a cosine schedule at
# half that run's peak rate, for 5,000 steps of 32 (160,000 frames, 2.7 epochs) over that run's
# 40,000 square frames (houses 0-999) and 20,000 more of the same houses from a 160x120 camera
# (640x480's field of view; other views: seed 2), which `xgx segmenter train` resizes to
# 128x128 as the segmenter resizes a 640x480 frame at inference (`to_network_frames`): a third
# of the frames are the squeezed view. Validation as before (square 128x128 frames); the
# 640x480 frames are scored after training (benchmarks/segmenter.sh cameras-eval).
exp_name: rednet_cameras
init_from: results/objectnav/segmenter_rednet_lite_128.pt
seed: 0
frames:
  split: train
  houses: 1000
  frames_per_house: 40
  width: 128
  height: 128
  object_fraction: 0.5
  negative_fraction: 0.15
  doorway_fraction: 0.1
  wall_fraction: 0.1
  distance_m: [0.3, 6.0]
  distance_bins: 6
  line_of_sight: true
  tilts_deg: [0.0, -30.0, 30.0, -60.0, 60.0]
  tilt_probs: [0.6, 0.2, 0.12, 0.05, 0.03]
  tilt_jitter_deg: 3.0
  height_jitter_m: 0.03
  seed: 0
camera_frames:
  split: train
  houses: 1000
  frames_per_house: 20
  width: 160
  height: 120
  object_fraction: 0.5
  negative_fraction: 0.15
  doorway_fraction: 0.1
  wall_fraction: 0.1
  distance_m: [0.3, 6.0]
  distance_bins: 6
  line_of_sight: true
  tilts_deg: [0.0, -30.0, 30.0, -60.0, 60.0]
  tilt_probs: [0.6, 0.2, 0.12, 0.05, 0.03]
  tilt_jitter_deg: 3.0
  height_jitter_m: 0.03
  seed: 2
val_frames:
  split: val
  houses: 100
  frames_per_house: 20
  width: 128
  height: 128
  object_fraction: 0.5
  negative_fraction: 0.15
  doorway_fraction: 0.1
  wall_fraction: 0.1
  distance_m: [0.3, 6.0]
  distance_bins: 6
  line_of_sight: true
  tilts_deg: [0.0, -30.0, 30.0, -60.0, 60.0]
  tilt_probs: [0.6, 0.2, 0.12, 0.05, 0.03]
  tilt_jitter_deg: 3.0
  height_jitter_m: 0.03
  seed: 1
model:
  widths: [8, 16, 32, 96]
  groups: 8
  stem: conv
  depth_stages: conv
optim:
  steps: 5000
  batch_size: 32
  lr: 0.0005
  warmup_steps: 200
  weight_decay: 0.0001
  class_weight_power: 0.5
augment:
  flip: true
  color_gain: 0.1
  brightness: 0.3
  contrast: 0.3
  saturation: 0.3
  rgb_noise_std: 8.0
  depth_noise_prob: 0.5
  depth_noise_multiplier: 2.0
  depth_edge_dropout: 0.5
  depth_holes_prob: 0.3
  depth_hole_size: 0.25
checkpoint_every: 250
eval_every: 1000
torch_threads: 1
