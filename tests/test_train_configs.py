"""Typed, grouped training configs: the committed YAML files give the same effective settings as
the flat files they replaced, and bad settings are refused by name."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import pytest

from xgx.train.rl_config import TrainConfig, load_config
from xgx.utils.checkpoint import leaves
from xgx.utils.config import from_dict

ROOT = Path(__file__).resolve().parents[1]

# the effective flat configs of the files before they were grouped (the old `load_config` on
# them, `asdict`, recorded by hand); `resume` was a bool then and is not part of a config file
_FINETUNE = {
    "il_checkpoint": "runs/il/cpu_frontier_all/latest.pt",
    "preset": "cpu",
    "split": "train",
    "dataset": None,
    "camera": "128",
    "embodiment": "habitat",  # embodiments did not exist: Habitat's agent
    "num_envs": 8,
    "vector": "sync",
    "rollout_steps": 64,
    "total_frames": 384000,
    "ppo": {
        "clip": 0.2,
        "epochs": 2,
        "num_minibatches": 2,
        "lr": 0.00025,
        "adam_eps": 1e-05,
        "entropy_coef": 0.0001,
        "value_coef": 0.5,
        "max_grad_norm": 0.2,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_value_loss": True,
        "normalize_advantages": True,
        "teacher_logprob": "executed",
        "mask_teacher": False,
        "anchor_coef": 0.0,  # no anchor to the start policy
    },
    "actor_lr": 2.5e-05,
    "critic_warmup_updates": 60,
    "actor_ramp_updates": 60,
    "handover": "xgx",  # the paper's switch, the only one then
    "delta_m": 2.5,
    "exploit_rules": "paper",
    "sync_fraction": 0.6,
    "min_rollout_fraction": 0.25,
    "ckpt_every": 10,
    "seed": 0,
    "threads": 1,
    "max_episode_steps": 500,
    "scene_repeat_episodes": 1,
    # STOP ownership did not exist: the explorer's head had STOP and teacher STOPs trained it
    "stop_owner": "explorer",
    "convert_stop": False,
    # the IL checkpoint's critic head as loaded (behaviour cloning had not trained it)
    "critic_init": "checkpoint",
    "max_minutes": 0.0,  # no time limit per invocation
    "record_digests": False,
    "progress": True,
}
OLD_FLAT = {
    "finetune_xgx": {**_FINETUNE, "mode": "xgx", "run_dir": "runs/train/xgx"},
    "finetune_ppo": {**_FINETUNE, "mode": "ppo", "run_dir": "runs/train/ppo"},
    "scratch_ppo": {
        **_FINETUNE,
        "mode": "ppo",
        "il_checkpoint": None,
        "ppo": {**_FINETUNE["ppo"], "entropy_coef": 0.01, "max_grad_norm": 0.5},  # type: ignore[dict-item]
        "actor_lr": 0.00025,
        "critic_warmup_updates": 0,
        "actor_ramp_updates": 1,
        "exploit_rules": "range",  # 'default' when it ran (`LEGACY_DEFAULT_RULES`)
        "run_dir": "runs/train/scratch",
    },
}


# the effective configs of issue 21's runs, recorded before `xgx train`'s defaults became the
# measured recipe: the files must keep meaning what their runs were trained with
_SCREEN1 = {
    **{k: v for k, v in _FINETUNE.items() if k not in ("ppo", "exploit_rules", "run_dir")},
    **_FINETUNE["ppo"],  # type: ignore[dict-item]
    "mode": "xgx",
    "il_checkpoint": "runs/il/v2_explorer/latest.pt",
    "scene_repeat_episodes": 8,
    "num_envs": 4,
    "exploit_rules": "range",  # 'default' when they ran (`LEGACY_DEFAULT_RULES`)
    "run_dir": "runs/train/xgx",
}
_SCREEN2 = {**_SCREEN1, "critic_init": "auto", "num_envs": 8, "anchor_coef": 0.5}
STOP_OWNER_RUNS = {
    "screen_stop_owner": _SCREEN1,
    "screen_stop_owner_v2": _SCREEN2,
    "scale_stop_owner": {
        **_SCREEN2,
        "il_checkpoint": "results/objectnav/stop_owner/il_explorer.pt",
        "total_frames": 1536000,
        "handover": "frontier",
        "delta_m": 5.0,
    },
}


@pytest.mark.parametrize("name", sorted(STOP_OWNER_RUNS))
def test_the_stop_owner_configs_keep_their_meaning(name: str) -> None:
    cfg = load_config(["--config", str(ROOT / "configs" / f"{name}.yaml")])
    new = leaves(asdict(cfg))
    # settings added since, at the values these runs had (the paper's reward was the only one)
    old = {
        **STOP_OWNER_RUNS[name],
        "resume": None,
        "overwrite": False,
        "device": "auto",
        "reward": "success",
    }
    assert new == old


def test_the_defaults_are_the_measured_recipe() -> None:
    """`xgx train` with no flags is row (c) of the scaled runs (configs/scale_stop_owner.yaml with
    benchmarks/stop_owner.sh's flags for it) from the same weights, converted to stop_owner=exploit
    in the file (`benchmarks/stop_owner.sh export-start`) instead of by --convert-stop."""
    recipe = load_config(
        ["--config", str(ROOT / "configs/scale_stop_owner.yaml"), "--stop-owner", "exploit",
         "--convert-stop", "--ppo.teacher-logprob", "behaviour"]
    )  # fmt: skip
    default = leaves(asdict(load_config([])))
    differ = {k: (v, default[k]) for k, v in leaves(asdict(recipe)).items() if default[k] != v}
    assert differ == {
        "il_checkpoint": (
            "results/objectnav/stop_owner/il_explorer.pt",
            "results/objectnav/stop_owner/il_start_exploit.pt",
        ),
        "convert_stop": (True, False),
        "vector": ("sync", "async"),  # where the envs step (in subprocesses: for more cores)
        # the teacher is the exploit module the agent runs with: today's default rules (the
        # recipe's runs trained with the defaults of then, 'range')
        "exploit_rules": ("range", "clear_line"),
    }


@pytest.mark.parametrize("name", sorted(OLD_FLAT))
def test_committed_yaml_gives_the_old_effective_config(name: str) -> None:
    cfg = load_config(["--config", str(ROOT / "configs" / f"{name}.yaml")])
    new = leaves(asdict(cfg))
    old = leaves(OLD_FLAT[name])
    assert {k: new[k] for k in old} == old
    # the only new settings, at the values of then (success: the only reward)
    assert set(new) - set(old) == {"resume", "overwrite", "device", "reward"}
    assert (new["resume"], new["overwrite"], new["device"], new["reward"]) == (
        None,
        False,
        "auto",
        "success",
    )


def test_unknown_keys_and_literal_values_are_refused_by_name(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("mode: xgxx\n")
    with pytest.raises(ValueError, match=r"mode must be one of 'ppo', 'xgx', not 'xgxx'"):
        load_config(["--config", str(f)])
    f.write_text("rollout:\n  num_envs: 2\n  rollout_step: 8\n")
    with pytest.raises(ValueError, match=r"unknown setting\(s\) rollout\.rollout_step"):
        load_config(["--config", str(f)])
    f.write_text("num_envs: 2\n")  # an old flat file: the message says where it went
    with pytest.raises(ValueError, match=r"num_envs \(settings are grouped: rollout\.num_envs\)"):
        load_config(["--config", str(f)])
    for bad, name in (
        ({"ppo": {"teacher_logprob": "sampld"}}, "ppo.teacher_logprob"),
        ({"exploit": {"exploit_rules": "papr"}}, "exploit.exploit_rules"),
        ({"start": {"preset": "gpu"}}, "start.preset"),
        ({"rollout": {"num_envs": "8"}}, "rollout.num_envs"),
    ):
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            from_dict(TrainConfig, bad, "test")
    with pytest.raises(SystemExit):  # tyro refuses a bad choice on the command line itself
        load_config(["--mode", "xgxx"])


@pytest.mark.parametrize(
    "flag", ["--num-envs", "--rollout-steps", "--ckpt-every", "--total-frames", "--ppo.epochs"]
)
def test_counts_that_must_be_positive_are_refused(flag: str) -> None:
    with pytest.raises(ValueError, match=f"{flag} must be positive, got 0"):
        load_config([flag, "0"])
