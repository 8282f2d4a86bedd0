"""The grounded MDP intermediate representation (IR) both front ends compile into.

A :class:`Model` is a factored, finite MDP:

* state variables (bool, enumerations of ground terms, bounded ints), per-step
  intermediate variables in evaluation order, and action variables;
* ground actions, each an assignment to the action variables with a
  precondition;
* for every intermediate and next-state variable a :class:`CPD`: an ordered
  decision list of (condition -> finite distribution) rules, first match wins,
  and a :class:`Default` for when nothing matches (PERSIST is a generated
  frame axiom, UNDEF is HYPE's semantics: the variable drops out);
* a reward (additive terms, RDDL, or a first-match list, HYPE), a terminal
  condition with its reward, discount, horizon and the initial state(s).

Everything is immutable; :func:`symbio.compiler.ir.validate.validate` checks a
model, :mod:`symbio.compiler.ir.json_form` gives its exact JSON form. Every entry
keeps the :class:`~symbio.errors.Location` it came from.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from ...errors import Location
from .expr import FALSE, Expr
from .values import Value, display_style, format_value


class VarType(str, enum.Enum):
    BOOL = "bool"
    INT = "int"
    ENUM = "enum"  # atoms and compound terms


class _Undef:
    """The value of a variable that has dropped out of the state (HYPE)."""

    _instance = None
    __slots__ = ()

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "UNDEF"

    def __bool__(self) -> bool:  # as a condition, an undefined test fails
        return False

    def __reduce__(self):
        return (_Undef, ())


UNDEF = _Undef()


@dataclass(frozen=True, slots=True)
class Variable:
    """A finite-domain variable; ``name`` is its ground atom."""

    name: Value
    domain: tuple[Value, ...]
    type: VarType
    source: Location | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return format_value(self.name, display_style(self.name))

    def index_of(self, value: Value) -> int:
        return self.domain.index(value)


@dataclass(frozen=True, slots=True)
class Outcome:
    """One branch of a distribution: ``value`` with probability ``prob``."""

    prob: Expr
    value: Expr


@dataclass(frozen=True, slots=True)
class Categorical:
    """A finite distribution; probabilities and values may read the state.

    DDC ``val``/``finite``/``uniform`` and RDDL ``Bernoulli``/``KronDelta``/
    ``Discrete`` all lower to this; outcomes with equal values add up.
    """

    outcomes: tuple[Outcome, ...]


@dataclass(frozen=True, slots=True)
class Rule:
    """``if condition then variable ~ dist`` (one ground clause instance)."""

    condition: Expr
    dist: Categorical
    source: Location | None = field(default=None, compare=False)


class DefaultKind(str, enum.Enum):
    PERSIST = "persist"  # keep the value at t (a frame axiom)
    UNDEF = "undef"      # drop out of the state (HYPE)
    ERROR = "error"      # a model error (RDDL: every cpf must define the value)
    VALUE = "value"      # a declared default value (effect variables)


@dataclass(frozen=True, slots=True)
class Default:
    """What a variable takes when no rule of its decision list matches."""

    kind: DefaultKind
    value: Value | None = None
    generated: bool = False  # True when symbio wrote it, not the author
    source: Location | None = field(default=None, compare=False)

    def describe(self) -> str:
        if self.kind is DefaultKind.PERSIST:
            return "keeps its value"
        if self.kind is DefaultKind.UNDEF:
            return "becomes undefined"
        if self.kind is DefaultKind.ERROR:
            return "is an error"
        return f"is {format_value(self.value)}"


@dataclass(frozen=True, slots=True)
class CPD:
    """The decision list of one variable (intermediate or next-state)."""

    rules: tuple[Rule, ...]
    default: Default


@dataclass(frozen=True, slots=True)
class Action:
    """A ground action: values for every action variable, and a precondition."""

    label: Value
    assignment: tuple[int, ...]
    precondition: Expr
    source: Location | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return format_value(self.label)


class RewardMode(str, enum.Enum):
    ADDITIVE = "additive"        # sum every term whose condition holds (RDDL)
    FIRST_MATCH = "first_match"  # the first term whose condition holds (HYPE)


@dataclass(frozen=True, slots=True)
class RewardTerm:
    condition: Expr
    value: Expr
    source: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class Reward:
    """R(s, a): may read the state, the action, intermediates and next state."""

    mode: RewardMode
    terms: tuple[RewardTerm, ...]


NO_REWARD = Reward(RewardMode.ADDITIVE, ())


@dataclass(frozen=True, slots=True)
class Invariant:
    """A condition every reachable state should satisfy (an RDDL state-invariant).

    Not part of the MDP's meaning (nothing evaluates it but ``symbio check``),
    so not part of the IR's JSON form either.
    """

    condition: Expr
    source: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class InitialState:
    """One initial state with its probability; ``values`` align with state_vars."""

    prob: float
    values: tuple  # Value or UNDEF per state variable


@dataclass(frozen=True, slots=True)
class Model:
    """A grounded, factored, finite MDP."""

    name: str
    language: str  # "ddc", "rddl" or "ir"
    state_vars: tuple[Variable, ...]
    action_vars: tuple[Variable, ...]
    actions: tuple[Action, ...]
    next_cpds: tuple[CPD, ...]  # aligned with state_vars, evaluated in that order
    reward: Reward
    initial: tuple[InitialState, ...]
    discount: float = 1.0
    horizon: int | None = None
    interm_vars: tuple[Variable, ...] = ()
    interm_cpds: tuple[CPD, ...] = ()  # aligned with interm_vars, in that order
    terminal: Expr = FALSE
    terminal_reward: Reward = NO_REWARD
    max_value: float | None = None  # HYPE's maxV, the optimistic value bound
    sources: tuple[str, ...] = ()
    info: tuple[tuple[str, object], ...] = ()  # front-end facts (counts, notes)
    # where the terminal condition was written (the first stop clause, RDDL's termination)
    # and the state invariants: for ``symbio check``, not in the JSON form (the digests stay)
    terminal_source: Location | None = field(default=None, compare=False)
    invariants: tuple[Invariant, ...] = field(default=(), compare=False)

    def info_dict(self) -> dict:
        return dict(self.info)

    @property
    def frame_axioms(self) -> tuple[tuple[str, int, Default], ...]:
        """The generated defaults: (layer name, variable index, default)."""
        found = []
        for layer, cpds in (("next", self.next_cpds), ("interm", self.interm_cpds)):
            for i, cpd in enumerate(cpds):
                if cpd.default.generated:
                    found.append((layer, i, cpd.default))
        return tuple(found)

    def action_label(self, index: int) -> str:
        style = "rddl" if self.language == "rddl" else "prolog"
        return format_value(self.actions[index].label, style)

    def variable(self, layer, index: int) -> Variable:
        from .expr import Layer

        table = {
            Layer.CUR: self.state_vars,
            Layer.NEXT: self.state_vars,
            Layer.INTERM: self.interm_vars,
            Layer.ACTION: self.action_vars,
        }[layer]
        return table[index]

    def may_be_undefined(self) -> tuple[tuple[bool, ...], tuple[bool, ...]]:
        """Which state and intermediate variables can be UNDEF (need a slot)."""
        state = tuple(
            cpd.default.kind is DefaultKind.UNDEF or any(init.values[i] is UNDEF for init in self.initial)
            for i, cpd in enumerate(self.next_cpds)
        )
        interm = tuple(cpd.default.kind is DefaultKind.UNDEF for cpd in self.interm_cpds)
        # PERSIST of an UNDEF initial value stays UNDEF: already covered by the init test.
        return state, interm
