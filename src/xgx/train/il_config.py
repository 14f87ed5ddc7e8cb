"""The config of `xgx il` (behaviour cloning), its checks, and what may not change on resume."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from xgx.policy.objectnav_net import PRESETS, PolicyConfig
from xgx.policy.stop import StopOwner
from xgx.utils.config import ResumeArg, check_literals, require_fraction, require_positive
from xgx.utils.device import Device

CHECKPOINT_KIND = "xgx-il"
REQUIRED_KEYS = frozenset({"kind", "model", "optimizer", "state", "il_config"})
# what a resumed run may not change: the data and its split, the batch layout the saved position
# refers to, the architecture (compared through the policy config) and the random streams
FIXED_ON_RESUME = (
    "extra_demos",
    "preset",
    "stop_owner",
    "exploit_steps",
    "num_streams",
    "chunk_len",
    "val_fraction",
    "max_episodes",
    "success_only",
    "seed",
)


@dataclass
class ILConfig:
    """Behaviour cloning of the explorer (inflection weighting, truncated BPTT)."""

    demos: str = "runs/demos/frontier_train"
    """demonstration folder written by `xgx demos`"""
    extra_demos: list[str] = field(default_factory=list)
    """more demonstration folders (the same camera and embodiment), their episodes appended after
    `demos`'s before the hold-out is drawn"""
    preset: Literal["cpu", "paper"] = "cpu"
    """policy preset: cpu or paper"""
    run_dir: str = "runs/il/cpu"
    """output folder (checkpoints, curve, TensorBoard)"""
    epochs: float = 10.0
    """passes over the training episodes"""
    num_streams: int = 16
    """episodes trained in parallel (the batch's N)"""
    chunk_len: int = 32
    """truncated-BPTT length (the batch's T)"""
    lr: float = 5e-4
    """Adam learning rate (cosine decay to 10% over the run)"""
    weight_decay: float = 0.0
    max_grad_norm: float = 1.0
    inflection_coef: float | None = None
    """weight of inflection steps (default: total steps / inflections, Habitat-Web)"""
    val_fraction: float = 0.05
    """held-out fraction of the episodes"""
    max_episodes: int | None = None
    """use at most this many (successful) demonstrations"""
    success_only: bool = True
    """train on the expert's successful episodes only"""
    stop_owner: StopOwner = "explorer"
    """who may call STOP (`xgx.policy.stop`): explorer (every expert step is a target),
    no_teacher_stop (the expert's exploit-module STOPs are not) or exploit (no STOP target;
    the head's STOP probability is 0)"""
    exploit_steps: Literal["keep", "drop"] = "drop"
    """with stop_owner=exploit: drop the expert's exploit-module steps from the targets (they
    stay in the sequences, with weight 0; needs recorded teacher flags), or keep them. Drop:
    the exploit module takes those steps at run time, and on the 400 val episodes it measured
    0.863 [0.825, 0.893] success / 0.411 SPL against keep's 0.835 [0.795, 0.868] / 0.388
    (intervals overlap; results/objectnav/stop_owner/)"""
    val_every: int = 200
    """updates between held-out loss/accuracy measurements"""
    ckpt_every: int = 500
    """updates between checkpoints"""
    eval_every: int = 0
    """updates between closed-loop evaluations (0: only at the end if eval_episodes > 0)"""
    eval_episodes: int = 0
    """validation ObjectNav episodes per closed-loop evaluation"""
    eval_camera: str = "128"
    """camera of the closed-loop evaluation (the demonstrations' camera)"""
    seed: int = 0
    threads: int = 2
    """torch CPU threads"""
    device: Device = "auto"
    """policy and learner: auto (cuda if torch sees a GPU), cpu or cuda"""
    resume: ResumeArg = None
    """continue from run_dir/latest.pt (plain --resume) or from the checkpoint given"""
    overwrite: bool = False
    """empty an existing run folder and start over"""
    progress: bool = True
    image_hw: tuple[int, int] | None = None
    """override the preset's input resolution (a divisor of the camera's)"""
    hidden_size: int | None = None
    """override the preset's GRU width"""


def validate(cfg: ILConfig) -> ILConfig:
    """`ValueError` naming the first setting that makes no sense; returns `cfg`."""
    check_literals(cfg)
    require_positive(cfg, ("epochs", "num_streams", "chunk_len", "lr", "val_every", "ckpt_every"))
    require_positive(cfg, ("threads", "max_episodes", "hidden_size", "max_grad_norm"))
    require_fraction(cfg, ("val_fraction",))
    for name in ("eval_every", "eval_episodes"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} must not be negative")
    return cfg


def policy_config(cfg: ILConfig) -> PolicyConfig:
    pcfg = PRESETS[cfg.preset]()
    if cfg.image_hw is not None:
        pcfg.image_hw = tuple(cfg.image_hw)  # type: ignore[assignment]
    if cfg.hidden_size is not None:
        pcfg.hidden_size = cfg.hidden_size
    return pcfg
