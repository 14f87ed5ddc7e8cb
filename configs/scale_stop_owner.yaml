# The scaled runs of issue 21 (item 3): the second screening round's fine-tuning dynamics
# (configs/screen_stop_owner_v2.yaml: zero critic, KL anchor 0.5, 1,024 frames per update) and the
# frontier expert's hand-over, at 4x the budget, 1.536M frames (1,500 updates), from the committed
# IL start (the same weights as runs/il/v2_explorer/latest.pt, exported without the optimiser). benchmarks/stop_owner.sh scale
# sets the mode, stop_owner, teacher ratio, seed and run folder by flags, and runs each in pieces
# of at most a session (--max-minutes), resuming from the committed checkpoint.
mode: xgx
stop_owner: explorer  # benchmarks/stop_owner.sh sets it per run (--stop-owner)
start:
  il_checkpoint: results/objectnav/stop_owner/il_explorer.pt
  critic_init: auto
env:
  split: train
  camera: "128"
rollout:
  num_envs: 8
  vector: sync
  rollout_steps: 64
schedule:
  total_frames: 1536000
  actor_lr: 2.5e-5
  critic_warmup_updates: 60
  actor_ramp_updates: 60
exploit:
  # the frontier expert's hand-over (goal range <= 5 m), as in the demonstrations the IL start was
  # cloned from: with it the start is at frontier's level on val (stop_owner/README.md), and the
  # checkpoints record it, so (b) and (c) are evaluated with it too
  handover: frontier
  # the teacher's rules these runs trained with: the defaults then, 'range' since the clear-line
  # study (their checkpoints record them as 'default', which reads as 'range')
  exploit_rules: range
run:
  ckpt_every: 10
  threads: 1
ppo:
  teacher_logprob: executed  # set per run (--ppo.teacher-logprob)
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 1.0e-4
  max_grad_norm: 0.2
  anchor_coef: 0.5
