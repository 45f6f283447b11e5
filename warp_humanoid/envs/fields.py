"""The one check that refuses names which are not fields of a configuration dataclass.

Every place that takes fields by name (``make_task_config``'s overrides, ``EnvOverrides``,
``RandomizationConfig.of``, the command line's ``KEY=VALUE`` overrides) raises the same one-line
ValueError: ``'w_foo' is not a reward field; known: apex_gain, ...``. Imports only the standard
library, so the configuration dataclasses stay light.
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


def with_article(noun: str) -> str:
    """``noun`` after its indefinite article: "a reward", "an env"."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


__all__ = ["field_names", "refuse_unknown_fields", "with_article"]
