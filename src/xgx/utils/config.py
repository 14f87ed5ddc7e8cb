"""Typed configs from YAML and checks of their values, shared by the trainers.

A trainer's config is a tree of dataclasses (grouped by concern); `--config FILE.yaml` gives its
defaults and the command-line flags (tyro) override them. `from_dict` builds the tree with
`dacite` in strict mode: an unknown key anywhere in the file is refused by its dotted name, a
`Literal` field refuses a value outside its choices, and every other value must have its field's
type (an integer is accepted where a float is expected; YAML lists become tuples). Values that
parse but make no sense (a count of 0) are refused by `require_positive` when the trainer starts;
every refusal is a `ValueError` naming the setting.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import dacite
import yaml
from tyro.constructors import PrimitiveConstructorSpec

T = TypeVar("T")

RESUME_LATEST = "latest"
"""the value of a plain `--resume`: the run folder's latest.pt"""


def _resume_value(args: list[str]) -> str:
    return args[0] if args else RESUME_LATEST


ResumeArg = Annotated[
    str | None,
    PrimitiveConstructorSpec(
        nargs=(0, 1),
        metavar="[CKPT]",
        instance_from_str=_resume_value,
        is_instance=lambda x: x is None or isinstance(x, str),
        str_from_instance=lambda x: [] if x in (None, RESUME_LATEST) else [str(x)],
    ),
]
"""`--resume` (this run folder's latest.pt) or `--resume path/to/ckpt.pt`; None: a new run"""

_DACITE = dacite.Config(strict=True, cast=[tuple], type_hooks={float: float})


def _dataclass_of(tp: Any) -> type | None:
    """The dataclass in a field type (`X` or `X | None`), if any."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    for arg in typing.get_args(tp):
        if dataclasses.is_dataclass(arg) and isinstance(arg, type):
            return arg
    return None


def unknown_keys(cls: type, data: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of the keys in `data` that are no field of `cls` (recursively)."""
    hints = typing.get_type_hints(cls, include_extras=False)
    names = {f.name for f in dataclasses.fields(cls)}
    out: list[str] = []
    for key, value in data.items():
        if key not in names:
            out.append(prefix + str(key))
            continue
        sub = _dataclass_of(hints[key])
        if sub is not None and isinstance(value, dict):
            out += unknown_keys(sub, value, f"{prefix}{key}.")
    return out


def setting_paths(cls: type, prefix: str = "") -> dict[str, str]:
    """Leaf name -> dotted path of every setting of a config tree (`rollout.num_envs`)."""
    hints = typing.get_type_hints(cls)
    out: dict[str, str] = {}
    for f in dataclasses.fields(cls):
        sub = _dataclass_of(hints[f.name])
        if sub is not None:
            out.update(setting_paths(sub, f"{prefix}{f.name}."))
        else:
            out.setdefault(f.name, prefix + f.name)
    return out


def from_dict(cls: type[T], data: dict[str, Any], source: str = "config") -> T:
    """`cls` built from nested dicts; `ValueError` naming the key for anything it cannot take."""
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a mapping of settings, got {type(data).__name__}")
    unknown = unknown_keys(cls, data)
    if unknown:
        where = setting_paths(cls)
        named = [
            f"{k} (settings are grouped: {where[k]})" if k in where and where[k] != k else k
            for k in unknown
        ]
        raise ValueError(f"{source}: unknown setting(s) {', '.join(named)}")
    try:
        return dacite.from_dict(cls, data, _DACITE)
    except dacite.WrongTypeError as exc:
        path, choices = exc.field_path, _literal_choices(exc.field_type)
        if choices is not None:
            raise ValueError(
                f"{source}: {path} must be one of {', '.join(map(repr, choices))}, "
                f"not {exc.value!r}"
            ) from None
        raise ValueError(f"{source}: {path} = {exc.value!r} is not a {exc.field_type}") from None
    except dacite.DaciteError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _literal_choices(tp: Any) -> tuple[Any, ...] | None:
    if typing.get_origin(tp) is Literal:
        return typing.get_args(tp)
    for arg in typing.get_args(tp):
        if typing.get_origin(arg) is Literal:
            return typing.get_args(arg)
    return None


def check_literals(obj: Any, prefix: str = "") -> None:
    """`ValueError` for a `Literal` field (anywhere in the tree) holding a value outside its
    choices: a config built in code, or a default that tyro does not check."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        choices = _literal_choices(hints[f.name])
        if choices is not None and value not in choices and value is not None:
            raise ValueError(
                f"{prefix}{f.name} must be one of {', '.join(map(repr, choices))}, not {value!r}"
            )
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            check_literals(value, f"{prefix}{f.name}.")


def load_yaml(cls: type[T], path: str | Path) -> T:
    """`cls` from a YAML file: the file's settings over `cls()`'s defaults, merged group by
    group (a group given in part keeps the parent's defaults for the rest, e.g. a trainer's
    own PPO settings); see `from_dict` for what is refused."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of settings, got {type(data).__name__}")
    unknown_first = unknown_keys(cls, data)
    if unknown_first:
        return from_dict(cls, data, str(path))  # raises, naming them
    return from_dict(cls, _merge(dataclasses.asdict(cls()), data), str(path))  # type: ignore[call-overload]


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def split_config_flag(argv: Sequence[str]) -> tuple[str | None, list[str]]:
    """(`--config` value or None, the other arguments); `--config=FILE` works too."""
    args = list(argv)
    for i, arg in enumerate(args):
        if arg == "--config":
            if i + 1 >= len(args):
                raise ValueError("--config needs a YAML file")
            return args[i + 1], args[:i] + args[i + 2 :]
        if arg.startswith("--config="):
            return arg.split("=", 1)[1], args[:i] + args[i + 1 :]
    return None, args


def require_positive(obj: Any, names: Iterable[str], prefix: str = "") -> None:
    """`ValueError` naming each of `names` (attributes of `obj`) that is not > 0 (None passes)."""
    for name in names:
        value = getattr(obj, name)
        if value is not None and not value > 0:
            flag = "--" + (prefix + name).replace("_", "-")
            raise ValueError(f"{flag} must be positive, got {value!r}")


def require_fraction(obj: Any, names: Iterable[str], prefix: str = "") -> None:
    """`ValueError` naming each of `names` that is outside [0, 1]."""
    for name in names:
        value = getattr(obj, name)
        if not 0.0 <= value <= 1.0:
            flag = "--" + (prefix + name).replace("_", "-")
            raise ValueError(f"{flag} must be in [0, 1], got {value!r}")
