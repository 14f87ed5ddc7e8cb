# A longer schedule for the segmenter of configs/segmenter_agent_views.yaml (issue 18): its
# network and augmentations, started from its finished 20,000 steps
# (results/objectnav/segmenter_agent_views/latest.pt, `init_from`), on twice the frames: houses
# 0-999 (the recipe's 0-499 and 500 more, 40 each), a fresh AdamW and a second cosine schedule
# at half the peak rate. Why: val mIoU still rose over the recipe's last 2,000 steps with the
# rate nearly decayed (0.743 -> 0.749, chair 0.528 -> 0.529), and chair falls with distance
# (0.68-0.70 within 2.2 m, 0.29 at 4-5 m), where more houses give more chairs seen small.
# Training houses 1000-1099 stay out: the calibration's frames (xgx segmenter calibrate).
exp_name: rednet_agent_views_long
init_from: results/objectnav/segmenter_agent_views/latest.pt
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
  steps: 10000
  batch_size: 32
  lr: 0.001
  warmup_steps: 300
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
eval_every: 2000
torch_threads: 1
