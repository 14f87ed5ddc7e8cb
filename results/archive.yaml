# Files under results/ that no committed command of today regenerates, and why each is kept.
# Every other file under results/ is named by the script under benchmarks/ that writes it (or the
# Makefile); tests/test_results_provenance.py checks both: a new file must be scripted or listed
# here. Fields: path (exact), produced_by (the command or hand), commit (the code it ran, or the
# commit that added a hand-written file), why (why no command of today rebuilds it, why it stays).

archived:
  # --- the first shipped agent, kept for the compatibility test of older checkpoints -----------
  - path: results/objectnav/xgx_cpu_v1.pt
    produced_by: >-
      benchmarks/finetune.sh (xgx train --config configs/finetune_xgx.yaml), then
      benchmarks/export_agent.py as it was at daa2bab (runs/train/xgx/latest.pt ->
      results/objectnav/xgx_cpu.pt); copied unchanged when a better agent was shipped
    commit: daa2bab
    why: >-
      The agent shipped until the STOP-ownership study (the paper's STOP ownership, 0.400 / SPL
      0.224 on the 400 val episodes with the default rules). Its checkpoint predates the grouped
      train config, so tests/objectnav/test_train_rl.py starts and resumes runs from it to keep
      older checkpoints working; benchmarks/export_agent.py now exports the newer run.
  # --- measured with code that no longer exists as an option -----------------------------------
  - path: results/objectnav/exploit_v6/stop0.95.json
    produced_by: &stop_cmd >-
      the command recorded in the file: xgx eval --agent exploit_lastmile --agent-option
      stop_distance_m=D --dataset data/objectnav/val_lastmile_g6_500.json.gz --episodes 500
      --camera paper --json --no-progress --out-dir runs/eval/lastmile_g6_stopD (D = 0.95, 1.0,
      1.05), with the phase switch of commit 1fca05b on the generator-v6 houses
    commit: 2bf5741
    why: &stop_why >-
      The phase switch then measured the goal's distance along each pixel's ray and left the
      exploit phase at once when the goal was seen only beyond exit_delta_m. Today's switch has
      distance=range but leaves only after exit_patience_steps (a60de8b), so no option of today
      reproduces these rows. The code was a tree between 2bf5741 (generator v6) and a60de8b (the
      switch back to z-depth); the exact commit was not recorded (the files hold no git head).
      Kept as the 'ray range' rows of exploit_v6/README.md (why the switch went back to
      z-depth). To rebuild: `git worktree add ../xgx-v6-range 2bf5741` and run the recorded
      command there.
  - path: results/objectnav/exploit_v6/stop1.0.json
    produced_by: *stop_cmd
    commit: 2bf5741
    why: *stop_why
  - path: results/objectnav/exploit_v6/stop1.05.json
    produced_by: *stop_cmd
    commit: 2bf5741
    why: *stop_why
  - path: results/objectnav/bench_env_8dd1842_128.json
    produced_by: >-
      xgx bench env --resolution 128 --steps 2000 --json (its recorded command), run from a git
      worktree of commit 8dd1842 (`git worktree add ../xgx-8dd1842 8dd1842`, then the command with
      that tree's src/ on PYTHONPATH)
    commit: 8dd1842
    why: >-
      The 'before' half of a same-window timing comparison: the renderer and env of 8dd1842
      timed at the same moment as today's bench_env.json (results/objectnav/README.md). A timing
      of old code on a shared machine at one moment: running the command today times today's
      code and load, not that comparison. Kept as the baseline the README's speed-up is read from.
  # --- assembled or written by hand --------------------------------------------------------------
  - path: results/objectnav/il/demos.json
    produced_by: >-
      by hand, from the demonstration folder of benchmarks/il.sh's `xgx demos --expert frontier
      ... --episodes 2320 --out-dir runs/demos/frontier_train` (its meta.json and summary.json,
      which that command rewrites) plus the recording's wall time, process count and notes
    commit: 4b5e040
    why: >-
      recording_wall_minutes, recording_processes and recording_note describe that one recording
      (chunks written 16:43-17:45 with a 20-minute stop for a planner crash); no command records
      them. Kept as the record of the demonstrations every IL and fine-tuned row was trained on
      (2,019 successful of 2,320); `meta` and `summary` regenerate into runs/demos/frontier_train/.
  - path: results/minigrid/README.md
    produced_by: written by hand
    commit: 2fee474
    why: the analysis of the MiniGrid results beside it (which of the paper's claims reproduce)
  - path: results/minigrid/ablations/README.md
    produced_by: written by hand
    commit: c0077d3
    why: the analysis of the teacher-forcing and advantage-normalisation ablations beside it
  - path: results/objectnav/README.md
    produced_by: written by hand
    commit: 6f57a7a
    why: the analysis of the ObjectNav results (env, exploit module, segmenter, status)
  - path: results/objectnav/benchmark/README.md
    produced_by: written by hand
    commit: 4bd9e19
    why: why the benchmark's rows differ from the paper's, the failure classes, the replays looked at
  - path: results/objectnav/exploit_v6/README.md
    produced_by: written by hand
    commit: a4e8dcd
    why: the analysis of the exploit module's last-mile rows beside it
  - path: results/objectnav/finetune/README.md
    produced_by: written by hand
    commit: 9a0391c
    why: the analysis of the fine-tuning comparison beside it
  - path: results/objectnav/il/README.md
    produced_by: written by hand
    commit: 929e79f
    why: the analysis of the demonstrations, behaviour cloning and the experts beside it
  - path: results/objectnav/stop_owner/README.md
    produced_by: written by hand
    commit: 43e4373
    why: the analysis of the STOP-ownership imitation and RL screening results beside it
  - path: results/objectnav/clear_line/README.md
    produced_by: written by hand
    commit: 285b0b5
    why: the analysis of the clear-line STOP rule's measurements beside it and in stop_owner/ (benchmarks/clear_line.sh, stop_owner.sh clear-line)
  - path: results/objectnav/robustness/README.md
    produced_by: written by hand
    commit: c4582f5
    why: the analysis of the robustness rows beside it (benchmarks/robustness.sh), and which rows are still to run
  - path: results/objectnav/malloc/README.md
    produced_by: written by hand
    commit: 59dc8fa
    why: the analysis of the allocator comparison beside it (benchmarks/malloc.sh)
  - path: results/objectnav/segmenter_camera/README.md
    produced_by: written by hand
    commit: 5d343eb
    why: the analysis of the operating point at 640x480 beside it (benchmarks/segmenter_camera.sh)
  - path: results/objectnav/segmenter_cameras/README.md
    produced_by: written by hand
    commit: e8ee9fa
    why: the analysis of the 4:3-view segmenter beside it (benchmarks/segmenter.sh cameras, cameras-eval)
  - path: results/objectnav/policy_runtime/README.md
    produced_by: written by hand
    commit: c81f613
    why: the analysis of the policy-runtime comparison beside it (benchmarks/policy_runtime.sh)
  - path: results/objectnav/inference/README.md
    produced_by: written by hand
    commit: a155bed
    why: the analysis of the shipped agent's inference choices beside it (benchmarks/inference.sh)
  - path: results/objectnav/prior_teacher/README.md
    produced_by: written by hand
    commit: 6c86ca4
    why: the analysis of issue 21's teacher route beside it (benchmarks/prior_teacher.sh)
