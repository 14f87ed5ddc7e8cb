"""`xgx benchmark objectnav`: the paper's tables on our task, from one resumable command.

It runs, in order, every stage whose output is missing, each as the `xgx` command a user would
type (logged under `runs/benchmark/`), then writes the report:
1. training: the episode files, the frontier demonstrations and behaviour cloning (IL), RL from
   scratch, IL -> RL with PPO and with XGX guidance (`configs/*.yaml`, 384k frames each: the
   earlier rows); a finished run is skipped, an interrupted one resumes from its checkpoint.
   The main rows' scaled runs are not trained here (below);
2. evaluation: every method on the same validation episodes (`--episodes`, 400 by default, from
   100 validation houses) with `xgx eval --trace`; an evaluation whose JSON exists is skipped
   (`benchmarks/finetune.sh` and `benchmarks/stop_owner.sh` write the shared rows' files), and
   a row whose checkpoint is not final is never evaluated;
3. report: `results/objectnav/benchmark/benchmark.{md,json}` (tables shaped like the paper's
   Tables 1-3 on the main rows, the earlier rows' own table, with 95% intervals and each row's
   training budget, read from its run; the rows still missing, with why), `bars.png` (success
   and SPL per main row) and `failures.png` (XGX's failures by class, `xgx.eval.failures`).

Stages and methods: `stages`; the report: `report`.

Two row sets (all see 128x128 RGB-D; the policies are the cpu preset, 64x64 input):
- main rows (`stages.MAIN`, Tables 1-3): the agents of the STOP-ownership study
  (`results/objectnav/stop_owner/`) with the exploit module's default rules
  (`exploit_rules=default`) and each agent's default hand-over (a policy the one its checkpoint
  records, frontier its own): frontier; IL + decomposition, the study's IL start (behaviour
  cloning on frontier demonstrations) converted so that only the exploit module stops, with the
  expert's hand-over; and the scaled runs from that start, 1.536M RL frames each, seed 0: (a)
  IL -> RL with PPO without the exploit module, (b) the same with it, (c) XGX with STOP owned by
  the exploit module, (c') XGX as the paper has it (the explorer may STOP, the executed teacher
  ratio); (b) and (c) also with the learned segmenter
  (`results/objectnav/segmenter_rednet_lite_128.pt`, at the operating point it records; a row
  made with another segmenter file is made again). The scaled runs are trained in pieces by
  `benchmarks/stop_owner.sh scale NAME MINUTES`; a row of one is evaluated and reported only
  once its committed `train.json` says `finished: true`, else listed as missing with the frames
  done. RL from scratch and IL alone (no exploit module, so no rules) are the earlier rows';
- earlier rows (`stages.EARLIER`, their own table): the paper's exploit rules
  (`exploit_rules=paper`), STOP owned by the explorer, 384k RL frames: RL only (PPO from a
  fresh policy, sparse success reward, DD-PPO analogue); IL only (behaviour cloning on the
  frontier expert's successful demonstrations, Habitat-Web analogue); IL -> RL (PPO fine-tuning
  of the IL policy, PIRLNav analogue); frontier (the classical frontier-exploration expert,
  privileged map of free space seen so far); IL and IL -> RL + decomposition (the exploit module
  at inference); XGX (fine-tuned with guidance, the exploit module at inference); the last two
  with the learned segmenter (the first one, `segmenter_rednet_lite_128_v1.pt`, as they were
  measured) and with ground-truth semantics.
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
