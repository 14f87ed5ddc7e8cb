"""The config of `xgx train`, grouped by concern, and how it is read from YAML and flags.

`TrainConfig` is a tree: `mode` and the groups `start` (where the policy comes from), `env`,
`rollout`, `schedule` (the frame budget and PIRLNav's actor schedule), `ppo`, `ddppo`, `exploit`
and `run` (folder, checkpoints, seed, logging). The YAML files in configs/ have the same
nesting:

    mode: xgx
    start: {il_checkpoint: runs/il/cpu_frontier_all/latest.pt}
    rollout: {num_envs: 8, vector: sync, rollout_steps: 64}
    schedule: {total_frames: 384000, critic_warmup_updates: 60, actor_ramp_updates: 60}
    ppo: {epochs: 2, num_minibatches: 2}

On the command line every group but `ppo` keeps its old flat flags (`--num-envs`,
`--total-frames`, `--run-dir`: the groups' prefixes are omitted, their names are unique), and PPO's
are `--ppo.epochs` etc. as before. `--config FILE.yaml` gives the defaults, flags override them;
an unknown key in the file or a value outside a `Literal`'s choices is refused by name
(`xgx.utils.config.from_dict`), counts that must be positive are checked by `validate`.

The defaults are the recipe measured in results/objectnav/stop_owner/ (issue 21): from the
committed behaviour cloning (`IL_START`), STOP owned by the exploit module, the frontier expert's
hand-over, the `behaviour` teacher ratio, a KL anchor to the start policy, 1.536M frames. The
configs of older runs pin what they were trained with (tests/test_train_configs.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import tyro

from xgx.algo.ppo import PPOConfig
from xgx.envs.objectnav.reward import Reward
from xgx.exploit.handover import DEFAULT_DELTA_M, HandoverPreset
from xgx.exploit.module import ExploitRules, resolve_exploit_rules
from xgx.policy.stop import StopOwner
from xgx.task.embodiment import embodiment_preset
from xgx.utils.config import (
    ResumeArg,
    check_literals,
    load_yaml,
    require_fraction,
    require_positive,
    split_config_flag,
)
from xgx.utils.device import Device

CHECKPOINT_KIND = "xgx-rl"
IL_START = "results/objectnav/stop_owner/il_start_exploit.pt"
"""the default start: `benchmarks/stop_owner.sh export-start`"""

Mode = Literal["ppo", "xgx"]
Preset = Literal["cpu", "paper"]
CriticInit = Literal["auto", "zero", "checkpoint"]


def objectnav_ppo() -> PPOConfig:
    """PIRLNav's fine-tuning PPO (2 epochs, 2 minibatches, clip 0.2, grad norm 0.2); `lr` is the
    critic's, `schedule.actor_lr` the actor's. With the measured choices of
    results/objectnav/stop_owner/ (issue 21): the exploit module's own probability in the ratio
    of teacher steps (`behaviour`) and a KL anchor of 0.5 to the start policy."""
    return PPOConfig(
        epochs=2,
        num_minibatches=2,
        lr=2.5e-4,
        entropy_coef=1e-4,
        max_grad_norm=0.2,
        teacher_logprob="behaviour",
        anchor_coef=0.5,
    )


@dataclass
class StartConfig:
    """Where the policy comes from."""

    il_checkpoint: str | None = IL_START
    """start from this `xgx il` (or `xgx train`) checkpoint (default: the committed behaviour
    cloning of the frontier expert, converted to stop_owner=exploit); none: a fresh `preset`
    policy (then also --ppo.anchor-coef 0)"""
    preset: Preset = "cpu"
    """policy preset when not starting from a checkpoint"""
    convert_stop: bool = False
    """allow an IL checkpoint trained with another `stop_owner` (its STOP logit is masked or
    unmasked; without this, a mismatch is an error)"""
    critic_init: CriticInit = "auto"
    """the critic head of a new run: zero (weights and bias 0, so every value is 0 and the first
    advantages are the discounted rewards), checkpoint (as loaded), or auto: zero from an `xgx
    il` checkpoint (behaviour cloning never trains the critic: its head is the random
    initialisation), as loaded from an `xgx train` one"""


@dataclass
class EnvConfig:
    """The ObjectNav environments."""

    split: str = "train"
    """dataset split (its default cached file)"""
    dataset: str | None = None
    """episode file (json.gz); overrides --split"""
    camera: str = "128"
    """camera preset: paper, 256, 128 or WxH (the embodiment's camera at that resolution)"""
    embodiment: str = "habitat"
    """robot trained as (docs/embodiments.md): habitat, stretch, d435i or a YAML file; recorded
    in the checkpoints"""
    max_episode_steps: int = 500
    """steps before an episode is truncated"""
    scene_repeat_episodes: int = 8
    """consecutive episodes an environment draws from one house (Habitat trains the same way:
    its episode iterator groups by scene and switches after 10,000 steps); a house switch
    costs a scene load and a compile, a repeat neither (`xgx bench train`)"""
    reward: Reward = "success"
    """what the trainer is paid (`xgx.envs.objectnav.reward`): success (the paper's sparse
    reward) or spl (a successful episode's SPL instead of 1: a shaped reward, label its rows)"""


@dataclass
class RolloutConfig:
    """What one process collects per update."""

    num_envs: int = 8
    """environments per process (8 x 64 steps: 512 frames per process and update; with 2
    processes the 1,024 of the measured runs)"""
    vector: Literal["async", "sync"] = "async"
    """environments in subprocesses (async) or in this process (sync)"""
    rollout_steps: int = 64
    """steps per environment per update (the last update of a run may be shorter)"""


@dataclass
class ScheduleConfig:
    """The budget and PIRLNav's actor schedule (in updates)."""

    total_frames: int = 1_536_000
    """environment steps over all processes; the last rollout is cut to end there (exactly, when
    num_envs x processes divides the frames left: `xgx.train.rl`)"""
    actor_lr: float = 2.5e-5
    """the actor's learning rate after the ramp"""
    critic_warmup_updates: int = 60
    """updates with the actor frozen"""
    actor_ramp_updates: int = 60
    """updates over which the actor's learning rate ramps from 0 to actor_lr"""


@dataclass
class DDPPOConfig:
    """Multi-process preemption of stragglers (DD-PPO)."""

    sync_fraction: float = 0.6
    """stop collecting once this fraction of processes finished (1: never)"""
    min_rollout_fraction: float = 0.25
    """a process collects at least this fraction of rollout_steps before it can be preempted"""


@dataclass
class ExploitOptions:
    """The exploit module and its switch (xgx mode)."""

    handover: HandoverPreset = "frontier"
    """when the exploit module takes over (`xgx.exploit.handover`): xgx (the paper: goal z-depth
    <= delta_m) or frontier (the frontier expert's: goal range <= 5 m, a larger map)"""
    delta_m: float | None = None
    """switch distance of the exploit module (none: the hand-over preset's, 2.5 m for xgx, 5 m
    for frontier; the config records the number)"""
    exploit_rules: ExploitRules = "default"
    """the exploit module's rules (`xgx.exploit.module.ExploitRules`): 'default' (today
    'clear_line'), 'clear_line', 'range' or 'paper'; the config records the rule set 'default'
    resolved to"""


@dataclass
class RunOptions:
    """The run folder, checkpoints, seed and logging."""

    run_dir: str = "runs/train/xgx"
    """output folder (config.yaml, curve.csv, ckpt/, latest.pt, summary.json, TensorBoard)"""
    resume: ResumeArg = None
    """continue from run_dir/latest.pt (plain --resume) or from the checkpoint given"""
    overwrite: bool = False
    """empty an existing run folder and start over"""
    ckpt_every: int = 10
    """updates between checkpoints (and one at the end)"""
    seed: int = 0
    """seeds the environments, the action sampling and the minibatches"""
    threads: int = 1
    """torch threads per process"""
    device: Device = "auto"
    """policy and learner: auto (cuda if torch sees a GPU), cpu or cuda (envs stay on the CPU)"""
    record_digests: bool = False
    """write a hash of the parameters after every update (multi-process tests)"""
    progress: bool = True
    """progress line with steps/s on stderr (process 0)"""
    max_minutes: float = 0.0
    """stop after the first update that ends past this many minutes of this invocation, with a
    checkpoint (0: no limit); the summary says `finished: false` and `--resume` continues: a run
    longer than a session, in pieces"""


@dataclass
class TrainConfig:
    """RL fine-tuning on ObjectNav (PPO or XGX), one or many processes (torchrun)."""

    mode: Mode = "xgx"
    """xgx: the exploit module acts (teacher-forced) in exploit states; ppo: the policy alone"""
    stop_owner: StopOwner = "exploit"
    """who may call STOP (`xgx.policy.stop`): explorer (the paper), no_teacher_stop (teacher
    STOP steps leave the policy loss) or exploit (the explorer's STOP probability is 0)"""
    start: tyro.conf.OmitArgPrefixes[StartConfig] = field(default_factory=StartConfig)
    env: tyro.conf.OmitArgPrefixes[EnvConfig] = field(default_factory=EnvConfig)
    rollout: tyro.conf.OmitArgPrefixes[RolloutConfig] = field(default_factory=RolloutConfig)
    schedule: tyro.conf.OmitArgPrefixes[ScheduleConfig] = field(default_factory=ScheduleConfig)
    ppo: PPOConfig = field(default_factory=objectnav_ppo)
    ddppo: tyro.conf.OmitArgPrefixes[DDPPOConfig] = field(default_factory=DDPPOConfig)
    exploit: tyro.conf.OmitArgPrefixes[ExploitOptions] = field(default_factory=ExploitOptions)
    run: tyro.conf.OmitArgPrefixes[RunOptions] = field(default_factory=RunOptions)


# settings a resumed run may not change (compared by name with the checkpoint's config): the
# policy's origin and architecture, what it observes, who teaches it, and its random streams
FIXED_ON_RESUME = (
    "mode",
    "stop_owner",
    "il_checkpoint",
    "preset",
    "camera",
    "embodiment",
    "handover",
    "delta_m",
    "exploit_rules",
    "seed",
)


def validate(cfg: TrainConfig) -> TrainConfig:
    """`ValueError` naming the first setting that makes no sense; returns `cfg`."""
    check_literals(cfg)
    require_positive(cfg.rollout, ("num_envs", "rollout_steps"))
    require_positive(cfg.schedule, ("total_frames",))
    require_positive(cfg.env, ("max_episode_steps",))
    embodiment_preset(cfg.env.embodiment)  # an unknown name or a bad file fails here
    require_positive(cfg.run, ("ckpt_every", "threads"))
    require_positive(cfg.ppo, ("epochs", "num_minibatches", "lr"), prefix="ppo.")
    require_fraction(cfg.ddppo, ("sync_fraction", "min_rollout_fraction"))
    if cfg.exploit.delta_m is None:  # recorded as a number, so resumes compare like with like
        cfg.exploit.delta_m = DEFAULT_DELTA_M[cfg.exploit.handover]
    # recorded by the rule set's name, for the same reason (a config saying 'default' predates
    # this and meant 'range': `legacy_rules_record`)
    cfg.exploit.exploit_rules = resolve_exploit_rules(cfg.exploit.exploit_rules)
    if cfg.ppo.anchor_coef < 0:
        raise ValueError("--ppo.anchor-coef must not be negative")
    if cfg.ppo.anchor_coef > 0 and cfg.start.il_checkpoint is None:
        raise ValueError(
            "--ppo.anchor-coef needs --il-checkpoint: the anchor is the start policy "
            "(from a fresh policy: --ppo.anchor-coef 0)"
        )
    for name in ("critic_warmup_updates", "actor_ramp_updates"):
        if getattr(cfg.schedule, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} must not be negative")
    return cfg


def load_config(argv: list[str]) -> TrainConfig:
    """`--config FILE.yaml` gives the defaults (the nesting of `TrainConfig`), other flags
    override them; the result is validated."""
    path, args = split_config_flag(argv)
    default = load_yaml(TrainConfig, path) if path is not None else TrainConfig()
    return validate(tyro.cli(TrainConfig, default=default, args=args))
