# RL from scratch (the benchmark's "DD-PPO, RL only" row, issue 8): a fresh cpu-preset policy,
# plain PPO on the sparse success reward, the same 384k-frame budget and rollout shape as the
# fine-tuning runs (configs/finetune_*.yaml). No critic warm-up (there is no actor worth
# protecting), DD-PPO's learning rate and entropy bonus. One process; with
# `torchrun --nproc_per_node K` the same file trains DD-PPO on K processes.
mode: ppo
stop_owner: explorer  # the default when these runs were made (issue 21 changed it)
start:
  il_checkpoint: null  # a fresh policy
  preset: cpu
  critic_init: checkpoint  # the fresh policy's own initialisation
env:
  split: train
  camera: "128"
  # the runs behind results/objectnav/finetune/ drew every episode from a new house
  scene_repeat_episodes: 1
rollout:
  num_envs: 8
  vector: sync
  rollout_steps: 64
schedule:
  total_frames: 384000
  actor_lr: 2.5e-4
  critic_warmup_updates: 0
  actor_ramp_updates: 1
run:
  ckpt_every: 10
  run_dir: runs/train/scratch
  threads: 1
ppo:
  teacher_logprob: executed
  anchor_coef: 0.0
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 0.01
  max_grad_norm: 0.5
exploit:
  handover: xgx
  delta_m: 2.5  # the default then (this PPO run never hands over)
  exploit_rules: range  # the default then, recorded as 'default' (never used by this PPO run)
