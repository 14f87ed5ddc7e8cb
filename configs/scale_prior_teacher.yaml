# The teacher route of issue 21 (benchmarks/prior_teacher.sh scale): configs/scale_stop_owner.yaml's
# recipe (zero critic, KL anchor 0.5, 1,024 frames per update, 1.536M frames, the frontier
# expert's hand-over) from the IL start cloned from the object-prior frontier with the stale
# frontier rule, and the exploit module's defaults of today (clear_line), which that expert's
# demonstrations were recorded with. The script sets mode, stop_owner, teacher ratio, seed and run
# folder by flags, and runs each in pieces of at most a session (--max-minutes).
mode: xgx
stop_owner: explorer  # set per run (--stop-owner)
start:
  il_checkpoint: results/objectnav/prior_teacher/il_explorer.pt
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
  handover: frontier  # the demonstrations' (goal range <= 5 m)
  exploit_rules: clear_line  # the demonstrations' (the module's defaults)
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
