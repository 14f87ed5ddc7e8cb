"""Typed `KEY=VALUE` options: one parser for every agent's `--agent-option` and for the configs
they set, coercing each value by the declared type of its target.

Targets declare types the usual way: a factory's annotated parameters (`option_types`) or a
dataclass's fields (`field_types`). Text is parsed by that type: `bool` (true/false, yes/no,
on/off, 1/0, in any case), `int`, `float`, `str`, `Literal[...]` (one of its names), `X | None`
('none' or 'null' for None). A value given as a Python object (an agent built in code) is
checked against the same type. Unknown keys are refused by name with the known keys listed, a
bad value with what the key accepts. Standard library only: every layer may use it.
"""

from __future__ import annotations

import dataclasses
import inspect
import numbers
import os
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Literal, TypeVar

TRUE_WORDS = frozenset({"true", "yes", "on", "1"})
FALSE_WORDS = frozenset({"false", "no", "off", "0"})
NONE_WORDS = frozenset({"none", "null"})

F = TypeVar("F", bound=Callable[..., Any])


class OptionError(ValueError):
    """A bad option: the message names the key, the value and what the key accepts."""


def choices_of(literal: Any) -> tuple[Any, ...]:
    """The values of a `Literal[...]` type (or of a tuple of choices, returned as is)."""
    if typing.get_origin(literal) is Literal:
        return typing.get_args(literal)
    return tuple(literal)


def _not_one_of(where: str, value: object, allowed: tuple[Any, ...]) -> OptionError:
    names = ", ".join(repr(a) for a in allowed)
    return OptionError(f"{where} must be one of {names}; got {value!r}")


def check_choice(where: str, value: object, choices: Any) -> None:
    """Raise `OptionError` unless `value` is one of `choices` (a `Literal[...]` or a tuple)."""
    allowed = choices_of(choices)
    if value not in allowed:
        raise _not_one_of(where, value, allowed)


def parse_bool(text: str, where: str = "value") -> bool:
    """'true'/'yes'/'on'/'1' -> True, 'false'/'no'/'off'/'0' -> False, in any case."""
    word = text.strip().lower()
    if word in TRUE_WORDS:
        return True
    if word in FALSE_WORDS:
        return False
    raise OptionError(
        f"{where}: {text!r} is not a boolean; expected one of true/false, yes/no, on/off, 1/0"
    )


def _describe(annotation: Any) -> str:
    if typing.get_origin(annotation) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(annotation))
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def coerce(where: str, value: Any, annotation: Any) -> Any:
    """`value` (text, or a Python object) as the type `annotation`; `OptionError` naming `where`
    if it is not one. `Any` (or no annotation) takes the value as given."""
    if annotation is Any or annotation is inspect.Parameter.empty:
        return value
    text = value.strip() if isinstance(value, str) else None
    if _is_union(annotation):
        members = typing.get_args(annotation)
        if type(None) in members and (
            value is None or (text is not None and text.lower() in NONE_WORDS)
        ):
            return None
        others = [m for m in members if m is not type(None)]
        if len(others) == 1:  # X | None: X's own message
            return coerce(where, value, others[0])
        for member in others:
            try:
                return coerce(where, value, member)
            except OptionError:
                continue
        raise OptionError(f"{where}: {value!r} is not {_describe(annotation)}")
    if typing.get_origin(annotation) is Literal:
        allowed = typing.get_args(annotation)
        for choice in allowed:
            if (text == str(choice)) if text is not None else (value == choice):
                return choice
        raise _not_one_of(where, value, allowed)
    if annotation is bool:
        if text is not None:
            return parse_bool(text, where)
        if type(value).__name__ in ("bool", "bool_"):  # numpy's booleans too
            return bool(value)
    elif annotation in (int, float):
        number = numbers.Integral if annotation is int else numbers.Real  # an int is a float too
        if text is not None:
            try:
                return annotation(text)
            except ValueError:
                pass
        elif isinstance(value, number) and not isinstance(value, bool):
            return annotation(value)
    elif annotation is str:
        if isinstance(value, str):
            return value
        if isinstance(value, os.PathLike):
            return os.fspath(value)
    elif isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        if text is not None:
            raise OptionError(
                f"{where} takes a {annotation.__name__}, which cannot be given as text"
            )
    else:  # a generic type (list[int], ...): objects given in code pass as they are
        if text is None:
            return value
        raise OptionError(f"{where} takes {_describe(annotation)}, which cannot be given as text")
    raise OptionError(f"{where}: {value!r} is not {_describe(annotation)}")


def field_types(cls: type, exclude: Iterable[str] = ()) -> dict[str, Any]:
    """Declared types of a dataclass's fields (resolved annotations), minus `exclude`."""
    hints = typing.get_type_hints(cls)
    skip = set(exclude)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.name not in skip}


def declares_options(types_of: Callable[[], dict[str, Any]]) -> Callable[[F], F]:
    """Mark a factory that takes `**options`: `types_of()` gives their declared types (see
    `option_types`)."""

    def mark(func: F) -> F:
        func.option_types = types_of  # type: ignore[attr-defined]
        return func

    return mark


def option_types(factory: Callable[..., Any]) -> dict[str, Any]:
    """Declared types of a factory's options: its parameters after the first (the environment
    it is built for), annotated, plus, for a factory that takes `**options`, those it declares
    with `declares_options`."""
    # a class's options are its constructor's (the signature of a class leaves out `self`)
    target = (
        next(vars(c)["__init__"] for c in factory.__mro__ if "__init__" in vars(c))
        if isinstance(factory, type)
        else factory
    )
    hints = typing.get_type_hints(target)
    params = list(inspect.signature(factory).parameters.values())[1:]
    out = {
        p.name: hints.get(p.name, Any)
        for p in params
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    }
    if any(p.kind == p.VAR_KEYWORD for p in params):
        declared = getattr(factory, "option_types", None)
        if declared is None:
            name = getattr(factory, "__qualname__", repr(factory))
            raise TypeError(f"{name} takes **options but declares none (use declares_options)")
        out.update(declared())
    return out


def split_items(items: Iterable[str], what: str = "option") -> dict[str, str]:
    """`['KEY=VALUE', ...]` -> {KEY: 'VALUE'}; refuses an item without '=' and a key given twice."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise OptionError(f"{what} {item!r} is not KEY=VALUE")
        if key in out:
            raise OptionError(f"{what} {key!r} given twice ({out[key]!r} and {value!r})")
        out[key] = value
    return out


def typed_options(
    options: Mapping[str, Any], known: Mapping[str, Any], where: str
) -> dict[str, Any]:
    """`options` (text or objects) coerced by the types in `known`; an unknown key is refused by
    name with the known keys listed."""
    unknown = [k for k in options if k not in known]
    if unknown:
        raise OptionError(
            f"{where}: unknown option {unknown[0]!r}; known options: {', '.join(sorted(known))}"
        )
    return {k: coerce(f"{where} option {k!r}", v, known[k]) for k, v in options.items()}
