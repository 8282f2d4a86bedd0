"""Backends plug in through a small protocol and an explicit registry.

A backend is a package plus one line in :func:`_builtin` (or a
:func:`register` call). It declares what it needs from a :class:`Problem`
(keys of :data:`NEEDS`: the enumerated flat model for exact methods, sampling
with likelihoods for Monte Carlo methods, a finite horizon) and its options
as a dataclass of :func:`symbio.options.option` fields, which the CLI turns
into ``symbio solve`` flags. ``--backend NAME`` looks the name up in the
registry; an unknown name lists the known ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from ..compiler.ir.model import Model
from ..compiler.mdp.flatten import DEFAULT_MAX_STATES, FlatModel, build_flat
from ..compiler.mdp.lazy import is_lazy
from ..errors import LimitError, UsageError
from ..options import build, specs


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


# successor branches a second a probe of the flat builder is given CPU time for (Problem.flat_model's ``work``): the
# interpreter's pace on a busy machine (0.6-1.2 million here; the table-driven kernel's is ten times that)
PROBE_RATE = 500_000


class Problem:
    """A model plus what backends derive from it, built once, on demand.

    Backends ask for the flat model with :meth:`flat_model`, within a state
    limit of their own if they have one; it is built once and shared by
    every backend that solves this problem.
    """

    def __init__(self, model: Model, max_states: int = DEFAULT_MAX_STATES):
        self.model = model
        self.max_states = max_states
        self.timings: dict[str, float] = {}
        self._flat: FlatModel | None = None
        self._too_big_at: int | None = None  # the smallest limit the enumeration went past

    def flat_model(self, limit: int | None = None, work: int | None = None, seconds: float | None = None) -> FlatModel:
        """The enumerated flat model, or a LimitError past ``min(limit, max_states)`` states.

        ``work``: a probe, which also stops (a LimitError) past that many successor branches or after
        ``seconds`` of CPU (default: what the builder takes for them at :data:`PROBE_RATE` branches a
        second); its failure is not remembered (a later call without a probe enumerates)."""
        if self._flat is not None:
            return self._flat
        limit = self.max_states if limit is None else min(limit, self.max_states)
        if self._too_big_at is not None and limit <= self._too_big_at:
            raise LimitError(f"more than {self._too_big_at} reachable states (raise --max-states)")
        if work is not None:
            self._flat = build_flat(self.model, limit, self.timings, max_transitions=work,
                                    budget_s=work / PROBE_RATE if seconds is None else seconds)
            return self._flat
        try:
            self._flat = build_flat(self.model, limit, self.timings)
        except LimitError:
            self._too_big_at = limit if self._too_big_at is None else max(limit, self._too_big_at)
            raise
        return self._flat

    @property
    def flat(self) -> FlatModel:
        """The flat model within ``max_states`` (see :meth:`flat_model`)."""
        return self.flat_model()

    def has_flat(self) -> bool:
        return self._flat is not None


NEEDS = {
    "enumerable": "an enumerable state space (the flat model, within --max-states)",
    "sampler": "sampling and likelihoods on the factored model",
    "finite_horizon": "a finite horizon",
}


class Backend(Protocol):
    """What a backend declares to the registry."""

    name: str
    description: str
    needs: frozenset[str]   # keys of NEEDS
    options: type           # a frozen dataclass of symbio.options fields (its flags)

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision: ...

    # optional: ``plans_lazily = True`` when it also plans on a lazy model (compiler/mdp/lazy.py:
    # not grounded, states met one at a time); ``warm_up()``, called once by callers about to make many decisions
    # (a robot session, ``compare``) so a backend can load what pays only then; ``prepare(problem, settings)``,
    # called before a session's first decision on a model (``evaluate``) to build that session outside its time


def solve(backend: Backend, problem: Problem, settings: SolveSettings) -> Decision:
    """``backend.solve`` once the problem has what the backend declares it needs.

    An unmet need is the user's error, said in the backend's terms (which
    need, and what to change), rather than a failure deep inside it. The
    flat model is left for the backend to ask for: a backend that keeps a
    session (VI's stored values, HYPE's episodes) may not need it again.
    """
    unknown = sorted(set(backend.needs) - set(NEEDS))
    if unknown:
        raise UsageError(f"--backend {backend.name} declares unknown needs {', '.join(unknown)}")
    if is_lazy(problem.model) and not getattr(backend, "plans_lazily", False):
        # a model that was not grounded (DDC's lazy path): only a sampling planner that asks for
        # nothing but samples, likelihoods and rewards per state can take it
        raise problem.model.finite_error(f"--backend {backend.name}")
    if "finite_horizon" in backend.needs:
        horizon = settings.horizon if settings.horizon is not None else problem.model.horizon
        if horizon is None:
            raise UsageError(f"--backend {backend.name} needs {NEEDS['finite_horizon']}: give --horizon H")
    try:
        return backend.solve(problem, settings)
    except LimitError as err:
        if "enumerable" in backend.needs and not problem.has_flat():  # the enumeration stopped
            raise LimitError(f"--backend {backend.name} needs {NEEDS['enumerable']}: {err.message}",
                             err.location, err.notes) from None
        raise


def settings_for(backend: Backend, *, horizon: int | None = None, discount: float | None = None,
                 seed: int | None = None, **values) -> SolveSettings:
    """SolveSettings with ``values`` checked against the backend's declared options.

    ``values`` maps option names to values; ``None`` means "not given", and
    only given options are passed on (the backend applies its defaults).
    """
    checked = build(backend.options, values, f"--backend {backend.name}")
    given = tuple((s.name, getattr(checked, s.name)) for s in specs(backend.options)
                  if values.get(s.name) is not None)
    return SolveSettings(horizon=horizon, discount=discount, seed=seed, options=given)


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


def _builtin() -> dict[str, Backend]:
    from .hype_mc import HypeBackend
    from .uct import UctBackend
    from .value_iteration import ValueIterationBackend

    return {"vi": ValueIterationBackend(), "hype": HypeBackend(), "uct": UctBackend()}


_REGISTRY: dict[str, Backend] = {}
ALIASES = {"value_iteration": "vi", "hype_mc": "hype"}


def registry() -> dict[str, Backend]:
    """Every known backend by name, in registration order."""
    if not _REGISTRY:
        _REGISTRY.update(_builtin())
    return _REGISTRY


def register(backend: Backend) -> None:
    """Add (or replace) a backend; its options become ``symbio solve`` flags."""
    registry()[backend.name] = backend


def unregister(name: str) -> None:
    registry().pop(name, None)


def get_backend(name: str) -> Backend:
    key = ALIASES.get(name, name)
    if key not in registry():
        known = ", ".join(f"{n} ({b.description})" for n, b in registry().items())
        raise UsageError(f"unknown backend {name!r}; known backends: {known}")
    return registry()[key]


def backend_names() -> list[str]:
    return list(registry())
