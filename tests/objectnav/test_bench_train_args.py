"""`xgx bench train`'s runs are `xgx train` configs: its arguments parse there, with the fresh
policy's settings and, when asked, the hand-over (the throughput benchmark pins the paper's to
compare with commits from before the frontier default)."""

from __future__ import annotations

from pathlib import Path

from xgx.bench.train import BenchTrainConfig, train_args
from xgx.train.rl_config import load_config


def test_the_bench_runs_xgx_train_with_its_settings_and_the_hand_over(tmp_path: Path) -> None:
    cfg = BenchTrainConfig(num_envs=3, rollout_steps=16, updates=2, warmup_updates=1)
    default = load_config(train_args(cfg, 2, tmp_path)[1:])
    assert (default.rollout.num_envs, default.rollout.rollout_steps) == (3, 16)
    assert default.schedule.total_frames == (2 + 1) * 16 * 3 * 2
    assert default.exploit.handover == "frontier"  # xgx train's default
    cfg.handover = "xgx"
    pinned = load_config(train_args(cfg, 1, tmp_path)[1:])
    assert pinned.exploit.handover == "xgx"
