"""`xgx benchmark objectnav`: the paper's tables on our task, from one resumable command.

It runs, in order, every stage whose output is missing, each as the `xgx` command a user would
type (logged under `runs/benchmark/`), then writes the report:
1. training: the episode files, the frontier demonstrations and behaviour cloning (IL), RL from
   scratch, IL -> RL with PPO and with XGX guidance (`configs/*.yaml`); a finished run is
   skipped, an interrupted one resumes from its checkpoint;
2. evaluation: every method on the same validation episodes (`--episodes`, 400 by default, from
   100 validation houses) with `xgx eval --trace`; an evaluation whose JSON exists is skipped
   (the fine-tuning comparison of `benchmarks/finetune.sh` writes the same files);
3. report: `results/objectnav/benchmark/benchmark.{md,json}` (tables shaped like the paper's
   Tables 1-3, with 95% intervals and each row's training budget, read from its run), `bars.png`
   (success and SPL per method) and `failures.png` (XGX's failures by class,
   `xgx.eval.failures`).

Stages and methods: `stages`; the report: `report`.

Methods (all see 128x128 RGB-D; the policies are the cpu preset, 64x64 input):
- RL only: PPO from a fresh policy, sparse success reward (DD-PPO analogue);
- IL only: behaviour cloning on the frontier expert's successful demonstrations (Habitat-Web
  analogue);
- IL -> RL: PPO fine-tuning of the IL policy (PIRLNav analogue);
- frontier: the classical frontier-exploration expert (privileged map of free space seen so far);
- IL -> RL + decomposition: the same policy with the exploit module at inference;
- XGX: fine-tuned with guidance, the exploit module at inference; with the learned segmenter
  (`results/objectnav/segmenter_rednet_lite_128.pt`) and with ground-truth semantics.
"""

from __future__ import annotations

import json
import sys

import tyro

from xgx.bench.benchmark.report import write_replays, write_report
from xgx.bench.benchmark.stages import BenchmarkConfig, run_all

__all__ = ["main"]


def main(argv: list[str]) -> int:
    cfg = tyro.cli(BenchmarkConfig, args=argv)
    if not cfg.report_only:
        run_all(cfg)
    report = write_report(cfg)
    if cfg.replays > 0:
        write_replays(cfg)
    sys.stdout.write(json.dumps({k: v["success"] for k, v in report["methods"].items()}) + "\n")
    return 0
