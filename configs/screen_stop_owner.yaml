# RL screening of STOP ownership and the teacher ratio (issue 21), at the old budget (384k
# frames) from the common IL start (behaviour cloning with stop_owner=explorer on the
# demonstrations of benchmarks/stop_owner.sh). Groups as `xgx.train.rl_config.TrainConfig`;
# benchmarks/stop_owner.sh sets the mode, stop_owner, teacher_logprob and run folder by flags.
# Two processes (torchrun) x 4 envs in-process x 64 steps = 512 frames per update, as the
# runs behind results/objectnav/finetune/ (one process x 8 envs).
mode: xgx
stop_owner: explorer  # benchmarks/stop_owner.sh sets it per run (--stop-owner)
start:
  il_checkpoint: runs/il/v2_explorer/latest.pt
  # these runs started with the IL checkpoint's untrained critic head
  critic_init: checkpoint
env:
  split: train
  camera: "128"
rollout:
  num_envs: 4
  vector: sync
  rollout_steps: 64
schedule:
  total_frames: 384000
  actor_lr: 2.5e-5
  critic_warmup_updates: 60
  actor_ramp_updates: 60
exploit:
  handover: xgx  # the paper's switch, the only one then
  delta_m: 2.5
  # the teacher's rules these runs trained with: the defaults then, 'range' since the clear-line
  # study (their checkpoints record them as 'default', which reads as 'range')
  exploit_rules: range
run:
  ckpt_every: 10
  threads: 1
ppo:
  teacher_logprob: executed  # set per run (--ppo.teacher-logprob)
  anchor_coef: 0.0  # no anchor: the first round
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 1.0e-4
  max_grad_norm: 0.2
