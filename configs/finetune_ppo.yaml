# RL fine-tuning from the IL checkpoint, plain PPO (issue 6): configs/finetune_xgx.yaml but
# for the mode and the run folder. One process, envs in-process (1 core).
mode: ppo
il_checkpoint: runs/il/cpu_frontier/latest.pt
split: train
camera: "128"
num_envs: 4
vector: sync
rollout_steps: 64
total_frames: 120000
actor_lr: 5.0e-5
critic_warmup_updates: 8
actor_ramp_updates: 16
delta_m: 2.5
ckpt_every: 20
run_dir: runs/train/ppo
threads: 1
ppo:
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 1.0e-4
  max_grad_norm: 0.2
  teacher_logprob: executed
