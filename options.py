"""Options that front ends and backends declare, and the CLI turns into flags.

A front end's or backend's options are one frozen dataclass whose fields say
everything the command line needs: the default, a help text, and where the
field's name does not give it, the flag (``--hype-mode`` for ``mode``), the
choices and a lower bound. :func:`specs` reads the declaration, :func:`build`
turns the values a user gave into the dataclass, checked, so a new option is
one field and no line of ``cli.py``::

    @dataclass(frozen=True)
    class HypeOptions:
        episodes: int | None = option(None, "episodes per decision", minimum=1)
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import UsageError


def option(default: Any, help: str, *, flag: str | None = None, choices: tuple[str, ...] | None = None,
           minimum: float | None = None, maximum: float | None = None, exclusive_minimum: bool = False,
           negative: str | None = None, metavar: str | None = None) -> Any:
    """A dataclass field that is also a command-line option.

    ``minimum``/``maximum`` bound a number (``exclusive_minimum``: strictly
    above); ``negative`` names the off switch of a boolean that defaults to
    true (``--no-frame-axioms``).
    """
    meta = {"help": help, "flag": flag, "choices": choices, "minimum": minimum, "maximum": maximum,
            "exclusive_minimum": exclusive_minimum, "negative": negative, "metavar": metavar}
    return dataclasses.field(default=default, metadata={"symbio.option": meta})


@dataclass(frozen=True)
class OptionSpec:
    """One declared option, as the command line sees it."""

    name: str                       # the dataclass field
    flag: str                       # "--eps-start"
    type: type                      # int, float, str or bool
    default: Any
    help: str
    choices: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    negative: str | None = None     # "--no-frame-axioms"
    metavar: str | None = None

    @property
    def dest(self) -> str:
        """The Python identifier of the flag (what click passes the command)."""
        return self.flag.lstrip("-").replace("-", "_")

    def check(self, value: Any, owner: str) -> Any:
        """``value`` converted to the option's type, or a UsageError naming the flag."""
        if value is None:
            return None
        kind = self.type
        try:
            if kind is bool:
                if not isinstance(value, bool):
                    raise TypeError
            elif kind is int:
                if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                    raise TypeError
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                value = int(value)
            elif kind is float:
                if isinstance(value, bool):
                    raise TypeError
                value = float(value)
                if not math.isfinite(value):
                    raise ValueError
            elif kind is str:
                if not isinstance(value, str):
                    raise TypeError
        except (TypeError, ValueError):
            raise UsageError(f"{self.flag} of {owner} takes {_kind_name(kind)} (got {value!r})") from None
        if self.choices is not None and value not in self.choices:
            raise UsageError(f"{self.flag} of {owner} is one of {', '.join(self.choices)} (got {value!r})")
        if self.minimum is not None and (value < self.minimum or (self.exclusive_minimum and value == self.minimum)):
            bound = f"above {self.minimum:g}" if self.exclusive_minimum else f"at least {self.minimum:g}"
            raise UsageError(f"{self.flag} of {owner} must be {bound} (got {value})")
        if self.maximum is not None and value > self.maximum:
            raise UsageError(f"{self.flag} of {owner} must be at most {self.maximum:g} (got {value})")
        return value


def _kind_name(kind: type) -> str:
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a text"}[kind]


def _base_type(hint) -> type:
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if args:
        hint = args[0]
    if hint not in (bool, int, float, str):
        raise TypeError(f"an option's type must be bool, int, float or str (or one of them | None), not {hint!r}")
    return hint


def specs(cls: type) -> tuple[OptionSpec, ...]:
    """The options a dataclass declares, in field order."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        meta = f.metadata.get("symbio.option")
        if meta is None:
            continue
        out.append(OptionSpec(
            name=f.name,
            flag=meta["flag"] or "--" + f.name.replace("_", "-"),
            type=_base_type(hints[f.name]),
            default=f.default,
            help=meta["help"],
            choices=meta["choices"],
            minimum=meta["minimum"],
            maximum=meta["maximum"],
            exclusive_minimum=meta["exclusive_minimum"],
            negative=meta["negative"],
            metavar=meta["metavar"],
        ))
    return tuple(out)


def build(cls: type, values: Mapping[str, Any], owner: str):
    """An instance of ``cls`` from ``values`` (field name -> value; ``None``: the default), checked."""
    by_name = {s.name: s for s in specs(cls)}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        known = ", ".join(s.flag for s in by_name.values()) or "none"
        raise UsageError(f"{owner} has no option {unknown[0]!r} (its options: {known})")
    given = {k: by_name[k].check(v, owner) for k, v in values.items() if v is not None}
    return cls(**given)


def validate(instance, owner: str):
    """Check every declared option of an instance made directly (not by :func:`build`)."""
    for spec in specs(type(instance)):
        spec.check(getattr(instance, spec.name), owner)
    return instance
