"""Backends plug in through a small protocol and an explicit registry.

A backend declares what it needs from a :class:`Problem`: ``"flat"`` (the
enumerated flat model, for exact methods) or ``"sampler"`` (sampling with
likelihoods on the factored model, for Monte Carlo methods). ``--backend
NAME`` looks the name up in :data:`REGISTRY`; an unknown name lists the
known ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

from ..compiler.mdp.flatten import DEFAULT_MAX_STATES, FlatModel, build_flat
from ..compiler.ir.model import Model
from ..errors import UsageError


@dataclass(frozen=True)
class SolveSettings:
    """What the user asked of a solve; ``None`` means the model's own value."""

    horizon: int | None = None
    discount: float | None = None
    seed: int | None = None
    options: tuple[tuple[str, object], ...] = ()  # backend-specific (episodes, deadline, ...)

    def option(self, name: str, default=None):
        return dict(self.options).get(name, default)


@dataclass(frozen=True)
class Decision:
    """A backend's answer for the root state (the JSON contract of ``solve``)."""

    action: str | None
    q: dict[str, float]
    value: float
    backend: str
    horizon: int | None
    discount: float
    time_s: float
    states: int | None
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {
            "action": self.action,
            "q": self.q,
            "value": self.value,
            "backend": self.backend,
            "horizon": self.horizon,
            "discount": self.discount,
            "time_s": self.time_s,
            "states": self.states,
        }
        out.update(self.extra)
        return out


class Problem:
    """A model plus what backends derive from it, built once, on demand."""

    def __init__(self, model: Model, max_states: int = DEFAULT_MAX_STATES):
        self.model = model
        self.max_states = max_states
        self.timings: dict[str, float] = {}

    @cached_property
    def flat(self) -> FlatModel:
        return build_flat(self.model, self.max_states, self.timings)

    def has_flat(self) -> bool:
        return "flat" in self.__dict__


class Backend(Protocol):
    name: str
    needs: str  # "flat" or "sampler"
    description: str

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision: ...


def resolve_horizon_discount(model: Model, settings: SolveSettings) -> tuple[int | None, float]:
    horizon = settings.horizon if settings.horizon is not None else model.horizon
    discount = settings.discount if settings.discount is not None else model.discount
    if not 0 < discount <= 1:
        raise UsageError(f"the discount must be in (0, 1] (got {discount})")
    if horizon is not None and horizon < 1:
        raise UsageError(f"the horizon must be at least 1 (got {horizon})")
    if horizon is None and discount >= 1:
        raise UsageError("an infinite horizon needs a discount below 1: give --horizon H or --discount G")
    return horizon, discount


def _registry() -> dict[str, Backend]:
    from .value_iteration import ValueIterationBackend

    backends: dict[str, Backend] = {"vi": ValueIterationBackend()}
    try:
        from .hype_mc import HypeBackend
    except ImportError as exc:  # only while the backend is absent from a checkout
        if "hype_mc" not in str(exc) and "HypeBackend" not in str(exc):
            raise
    else:
        backends["hype"] = HypeBackend()
    return backends


REGISTRY: dict[str, Backend] = {}
ALIASES = {"value_iteration": "vi", "hype_mc": "hype"}


def get_backend(name: str) -> Backend:
    if not REGISTRY:
        REGISTRY.update(_registry())
    key = ALIASES.get(name, name)
    if key not in REGISTRY:
        known = ", ".join(f"{n} ({b.description})" for n, b in sorted(REGISTRY.items()))
        raise UsageError(f"unknown backend {name!r}; known backends: {known}")
    return REGISTRY[key]


def backend_names() -> list[str]:
    if not REGISTRY:
        REGISTRY.update(_registry())
    return sorted(REGISTRY)
