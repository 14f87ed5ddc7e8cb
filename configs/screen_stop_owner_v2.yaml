# RL screening of STOP ownership and the teacher ratio (issue 21), second round: the first
# round's settings (configs/screen_stop_owner.yaml) with the fine-tuning dynamics fixed.
# - the critic head starts at zero (start.critic_init auto: behaviour cloning never trains it,
#   and its random head gave explained variance -2.8 at the start and below 0 for whole runs);
# - a KL anchor to the start policy on the explorer's steps (ppo.anchor_coef; both first-round
#   runs drifted: entropy 0.65 -> 0.44 and training success 0.90 -> 0.61 within 100 updates
#   of the actor's ramp, with explored KL per update below 1e-4: a random walk, not a signal);
# - 1,024 frames per update (2 processes x 8 envs x 64 steps) instead of 512.
# Same budget (384k frames), same start (runs/il/v2_explorer/latest.pt).
mode: xgx
stop_owner: explorer  # benchmarks/stop_owner.sh sets it per run (--stop-owner)
start:
  il_checkpoint: runs/il/v2_explorer/latest.pt
  critic_init: auto
env:
  split: train
  camera: "128"
rollout:
  num_envs: 8
  vector: sync
  rollout_steps: 64
schedule:
  total_frames: 384000
  actor_lr: 2.5e-5
  critic_warmup_updates: 60
  actor_ramp_updates: 60
exploit:
  handover: xgx  # the paper's switch (the hofrontier run sets frontier by flag)
  # delta_m: the hand-over preset's (xgx, the default: 2.5 m z-depth; frontier: 5 m range)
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
