"""Append one line per training piece to a run's sessions.jsonl: how many sessions, frames and
hours a resumed row took (benchmarks/stop_owner.sh and benchmarks/prior_teacher.sh, `scale`).

    .venv/bin/python benchmarks/log_piece.py TRAIN_JSON SESSIONS_JSONL

TRAIN_JSON is the piece's `xgx train` summary (frames, finished, invocation_seconds: this piece,
seconds: the whole run so far); the line adds the date and the commit the piece ran at.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time


def main(train_json: str, sessions: str) -> None:
    with open(train_json) as f:
        s = json.load(f)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    line = {
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "frames": s["frames"],
        "finished": s["finished"],
        "piece_seconds": round(s["invocation_seconds"], 1),
        "run_seconds": round(s["seconds"], 1),
        "commit": commit.stdout.strip(),
    }
    with open(sessions, "a") as f:
        f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:])
