# RL fine-tuning from the IL checkpoint, XGX guidance (issue 6); the PPO baseline is
# configs/finetune_ppo.yaml, identical but for the mode. One process, envs in-process (1 core).
mode: xgx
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
run_dir: runs/train/xgx
threads: 1
ppo:
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 1.0e-4
  max_grad_norm: 0.2
  teacher_logprob: executed
