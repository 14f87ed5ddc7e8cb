# RL fine-tuning from the IL checkpoint, plain PPO (issue 6): configs/finetune_xgx.yaml but
# for the mode and the run folder. Groups as `xgx.train.rl_config.TrainConfig`; flags override.
# One process, envs in-process (1 core); 8 envs x 64 steps = 512 frames per update.
# PIRLNav schedule: the actor is frozen for the first 60 updates (~31k frames) while the critic
# head learns, then its learning rate ramps to actor_lr over 60 updates.
mode: ppo
stop_owner: explorer  # the default when these runs were made (issue 21 changed it)
start:
  il_checkpoint: runs/il/cpu_frontier_all/latest.pt
  # these runs started with the IL checkpoint's untrained critic head
  critic_init: checkpoint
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
  actor_lr: 2.5e-5
  critic_warmup_updates: 60
  actor_ramp_updates: 60
exploit:
  handover: xgx  # the paper's switch, the only one then
  delta_m: 2.5
  # the exploit rules these runs were trained with (the defaults before the last-mile study)
  exploit_rules: paper
run:
  ckpt_every: 10
  run_dir: runs/train/ppo
  threads: 1
ppo:
  anchor_coef: 0.0  # no anchor to the start policy
  epochs: 2
  num_minibatches: 2
  lr: 2.5e-4
  clip: 0.2
  entropy_coef: 1.0e-4
  max_grad_norm: 0.2
  teacher_logprob: executed
