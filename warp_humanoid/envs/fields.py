"""The one check that refuses names which are not fields of a configuration dataclass.

Every place that takes fields by name (``make_task_config``'s overrides, ``EnvOverrides``,
``RandomizationConfig.of``, the command line's ``KEY=VALUE`` overrides) raises the same one-line
ValueError: ``'w_foo' is not a reward field; known: apex_gain, ...``; and the one way a dotted
name (``commands.vx_range``) reaches a field of a nested configuration (:func:`replace_fields`).
Imports only the standard library, so the configuration dataclasses stay light.
"""

from __future__ import annotations

import dataclasses
from typing import Iterable


def field_names(cls: type) -> tuple[str, ...]:
    """Names of the fields of dataclass ``cls``, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(cls))


def refuse_unknown_fields(known: type | Iterable[str], given: Iterable[str], what: str, prefix: str = "") -> None:
    """Raise ValueError unless every name of ``given`` is one of ``known`` (a dataclass, whose field
    names are taken, or the names themselves).

    ``what`` names the kind of field in the message (``reward`` -> "is not a reward field"), and
    ``prefix`` goes before it (``"--reward w_foo=1: "``). The unknown names are listed sorted, as
    are the known ones."""
    allowed = field_names(known) if isinstance(known, type) else tuple(known)
    unknown = sorted(set(given) - set(allowed))
    if not unknown:
        return
    names = ", ".join(repr(n) for n in unknown)
    verb = f"is not {with_article(what)} field" if len(unknown) == 1 else f"are not {what} fields"
    raise ValueError(f"{prefix}{names} {verb}; known: {', '.join(sorted(allowed))}")


def replace_fields(obj, changes: dict, what: str = "config"):
    """A copy of dataclass instance ``obj`` with ``changes`` applied, where a key is a field name or a
    dotted path into a nested dataclass field (``commands.vx_range``: ``obj.commands`` replaced with
    its ``vx_range`` changed), so one field of a nested configuration is set without restating the
    rest. A whole-field key and dotted keys under it combine: the dotted ones apply on top. Every
    replaced dataclass validates again (``__post_init__``). ValueError (one line, naming the path
    from ``what``) for an unknown name, a dotted path through a field that is not a dataclass, or
    through one that is None in ``obj``."""
    direct: dict = {}
    nested: dict = {}
    for key, value in changes.items():
        head, dot, rest = key.partition(".")
        if dot:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[key] = value
    refuse_unknown_fields(type(obj), list(direct) + list(nested), what)
    for head, sub in nested.items():
        inner = direct.get(head, getattr(obj, head))
        if inner is None:
            raise ValueError(f"{what}.{head} is None here, so {', '.join(f'{head}.{k}' for k in sub)} "
                             f"cannot be set; set the whole {head} or use a task that has one")
        if not dataclasses.is_dataclass(inner) or isinstance(inner, type):
            raise ValueError(f"{what}.{head} is not a group of fields, so {head}.{next(iter(sub))} names nothing")
        direct[head] = replace_fields(inner, sub, f"{what}.{head}")
    return dataclasses.replace(obj, **direct) if direct else obj


def with_article(noun: str) -> str:
    """``noun`` after its indefinite article: "a reward", "an env"."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


__all__ = ["field_names", "refuse_unknown_fields", "replace_fields", "with_article"]
