"""Benchmarks (print JSON): `env` (renderer and env throughput), `exploit` (exploit module time
per step), `trainer` (MiniGrid PPO trainer), `train` (`xgx train` steps/s over processes) and
`benchmark` (the paper's tables on ObjectNav). Each exposes `main(argv)` for `xgx.cli`."""
