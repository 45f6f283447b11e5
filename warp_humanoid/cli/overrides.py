"""``KEY=VALUE`` command-line overrides parsed against a dataclass's field types.

The fields and their types come from ``dataclasses.fields`` and the class's annotations, so a new
field is settable from the command line without touching this module. Supported types: ``bool``
(true/false/1/0), ``int``, ``float``, ``str``, ``tuple[T, ...]`` and ``tuple[T1, T2]`` of those
(comma-separated), ``Optional[T]`` (``none`` for None). A dotted key reaches a field of a nested
configuration dataclass (``--env commands.fast_fraction=0.3``). Every error is one line naming the flag,
the field and what is allowed, e.g. ``--reward w_foo=1: 'w_foo' is not a reward field; known: ...`` or
``--ppo init_std: 'abc' is not a float``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Union

from warp_humanoid.envs.fields import refuse_unknown_fields, replace_fields, with_article

_TRUE, _FALSE = ("true", "1"), ("false", "0")


def field_types(cls: type) -> dict[str, Any]:
    """Field name -> resolved type of dataclass ``cls`` (string annotations evaluated)."""
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # an annotation that does not evaluate: fall back to the raw ones
        hints = {}
    return {f.name: hints.get(f.name, f.type) for f in dataclasses.fields(cls)}


def type_name(tp: Any) -> str:
    """How a field type reads in an error message: ``float``, ``tuple of int``, ``float or none``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return " or ".join(type_name(a) for a in inner) + (" or none" if len(inner) < len(args) else "")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"comma-separated {type_name(args[0])}s"
        return "comma-separated (" + ", ".join(type_name(a) for a in args) + ")"
    return getattr(tp, "__name__", str(tp))


def parse_value(text: str, tp: Any) -> Any:
    """``text`` as a value of type ``tp``; ValueError (message: what it is not) otherwise."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) < len(args) and text.lower() == "none":
            return None
        for a in inner:
            try:
                return parse_value(text, a)
            except ValueError:
                pass
        raise ValueError(f"{text!r} is not {with_article(type_name(tp))}")
    if origin is tuple:
        if any(typing.get_origin(a) is tuple for a in args):
            raise ValueError("a tuple of tuples cannot be set from the command line")
        parts = [p.strip() for p in text.split(",")] if text.strip() else []
        elems = [args[0]] * len(parts) if len(args) == 2 and args[1] is Ellipsis else list(args)
        if len(elems) != len(parts):
            raise ValueError(f"{text!r} is not {type_name(tp)}")
        try:
            return tuple(parse_value(p, e) for p, e in zip(parts, elems))
        except ValueError:
            raise ValueError(f"{text!r} is not {type_name(tp)}") from None
    if tp is bool:
        if text.lower() in _TRUE + _FALSE:
            return text.lower() in _TRUE
        raise ValueError(f"{text!r} is not a bool (true, false, 1 or 0)")
    if tp in (int, float, str):
        try:
            return tp(text)
        except ValueError:
            raise ValueError(f"{text!r} is not {with_article(tp.__name__)}") from None
    raise ValueError(f"{with_article(type_name(tp))} cannot be set from the command line")


def nested_dataclass(tp: Any) -> type | None:
    """The configuration dataclass a field of type ``tp`` holds (``CommandConfig`` for
    ``Optional[CommandConfig]``, ``TerrainConfig`` for ``Union[TerrainConfig, str, None]``), or
    None if it holds none or several."""
    if typing.get_origin(tp) in (Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if isinstance(a, type) and dataclasses.is_dataclass(a)]
        tp = inner[0] if len(inner) == 1 else None
    return tp if isinstance(tp, type) and dataclasses.is_dataclass(tp) else None


def key_type(cls: type, key: str, what: str, known: list[str], prefix: str) -> Any:
    """The type of field ``key`` of dataclass ``cls``, a dotted key walking into nested
    configuration dataclasses; ValueError (``prefix`` first) for a name that is not a field."""
    head, dot, rest = key.partition(".")
    refuse_unknown_fields(known, [head], what, prefix=prefix)
    tp = field_types(cls)[head]
    if not dot:
        return tp
    sub = nested_dataclass(tp)
    if sub is None:
        raise ValueError(f"{prefix}{head!r} is {with_article(type_name(tp))}, not a group of fields")
    return key_type(sub, rest, f"{what}.{head}", list(field_types(sub)), prefix)


def parse_overrides(cls: type, items: list[str], flag: str, what: str,
                    refused: dict[str, str] | None = None) -> dict[str, Any]:
    """Typed values of the ``KEY=VALUE`` strings ``items`` for fields of dataclass ``cls``.

    ``flag`` (``--reward``) and ``what`` (``reward``) name them in errors; ``refused`` maps field
    names that are set another way to the hint shown when one is given (``{"seed": "use --seed"}``).
    A later item wins on the same key. Raises ValueError with a one-line message."""
    refused = refused or {}
    known = [n for n in field_types(cls) if n not in refused]
    values: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE")
        if key in refused:
            raise ValueError(f"{flag} {key}: {refused[key]}")
        tp = key_type(cls, key, what, known, prefix=f"{flag} {key}={text}: ")
        try:
            values[key] = parse_value(text, tp)
        except ValueError as e:
            raise ValueError(f"{flag} {key}: {e}") from None
    return values


def apply_overrides(obj: Any, items: list[str], flag: str, what: str,
                    refused: dict[str, str] | None = None) -> Any:
    """A copy of dataclass instance ``obj`` with ``items`` applied (``parse_overrides``); the
    class's own validation (``__post_init__``) runs again, its ValueError prefixed with ``flag``."""
    values = parse_overrides(type(obj), items, flag, what, refused)
    try:
        return replace_fields(obj, values, what)
    except ValueError as e:
        raise ValueError(f"{flag}: {e}") from None


__all__ = ["field_types", "type_name", "parse_value", "nested_dataclass", "key_type", "parse_overrides", "apply_overrides"]
