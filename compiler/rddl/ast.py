"""symbio's own syntax tree of an RDDL domain and instance.

The readers (:mod:`.read`) parse the text with pyrddl or, for the RDDL
2018 syntax, with pyRDDLGym's parser, and one adapter turns either parse tree
(nested tuples tagged with strings) into these classes. Everything after
reading works on this tree: the grounder never sees a parser's tuples.

Expression nodes are frozen, slotted dataclasses. Declarations keep the
:class:`~symbio.errors.Location` of their text so grounding errors can point
at the cpf or pvariable they are about.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import Location

# --- expressions ------------------------------------------------------------------


class Node:
    """Base class of RDDL expression nodes."""

    __slots__ = ()


@dataclass(frozen=True, slots=True)
class Num(Node):
    value: int | float


@dataclass(frozen=True, slots=True)
class Bool(Node):
    value: bool


@dataclass(frozen=True, slots=True)
class Lit(Node):
    """An enum literal (``@high``) or an object constant (``c1``, ``@c1``)."""

    name: str


@dataclass(frozen=True, slots=True)
class VarRef(Node):
    """A typed variable ``?x`` bound by a cpf head, a quantifier or an aggregation."""

    name: str


@dataclass(frozen=True, slots=True)
class Fluent(Node):
    """``name(args)``, ``name'(args)`` (primed: the next state) or a bare ``name``."""

    name: str
    args: tuple[Node, ...] = ()
    primed: bool = False


@dataclass(frozen=True, slots=True)
class Unary(Node):
    op: str  # "~", "-", "+"
    arg: Node


BINARY_OPS = ("+", "-", "*", "/", "^", "&", "|", "=>", "<=>", "==", "~=", "<", "<=", ">", ">=")


@dataclass(frozen=True, slots=True)
class Binary(Node):
    op: str
    left: Node
    right: Node


AGGREGATIONS = ("sum", "prod", "avg", "min", "max", "forall", "exists")  # argmax, argmin: pyRDDLGym's


@dataclass(frozen=True, slots=True)
class Aggregate(Node):
    """``op_{?x : t, ...} body``: sum, prod, avg, min, max, forall, exists, argmax, argmin."""

    op: str
    params: tuple[tuple[str, str], ...]  # (variable, type)
    body: Node


@dataclass(frozen=True, slots=True)
class Call(Node):
    """A function ``name[args]``: exp, ln, abs, min, max, pow, ..."""

    name: str
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class If(Node):
    cond: Node
    then: Node
    else_: Node


@dataclass(frozen=True, slots=True)
class Case:
    value: Node | None  # None for ``default``
    expr: Node


@dataclass(frozen=True, slots=True)
class Switch(Node):
    subject: Node
    cases: tuple[Case, ...]


@dataclass(frozen=True, slots=True)
class Dist(Node):
    """A distribution: Bernoulli, KronDelta, DiracDelta, Normal, Uniform, ..."""

    name: str
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Discrete(Node):
    """``Discrete(type, v1 : p1, ...)``; ``UnnormDiscrete`` normalises the weights."""

    type_name: str
    cases: tuple[tuple[Node, Node], ...]  # (value, probability)
    normalise: bool = False


@dataclass(frozen=True, slots=True)
class Unsupported(Node):
    """A construct that parses but that symbio does not ground (argmax, matrices, ...)."""

    what: str


# --- declarations -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TypeDecl:
    name: str
    enum_values: tuple[str, ...] | None  # None: an object type (objects come from the instance)
    location: Location | None = field(default=None, compare=False)


FLUENT_KINDS = ("non-fluent", "state-fluent", "action-fluent", "interm-fluent", "derived-fluent", "observ-fluent")


@dataclass(frozen=True, slots=True)
class PVarDecl:
    name: str
    kind: str  # one of FLUENT_KINDS
    range: str  # bool, int, real, or a type name
    params: tuple[str, ...]
    default: object = None  # bool, int, float or a literal name; None when not given
    level: int | None = None
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class CpfDecl:
    fluent: str
    primed: bool
    params: tuple[str, ...]  # the head's variables, "?x"
    expr: Node
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class Formula:
    """A located constraint, precondition, invariant or termination condition."""

    expr: Node
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class DomainAST:
    name: str
    requirements: tuple[str, ...]
    types: tuple[TypeDecl, ...]
    pvariables: tuple[PVarDecl, ...]
    cpfs: tuple[CpfDecl, ...]
    reward: Node | None
    preconditions: tuple[Formula, ...] = ()
    constraints: tuple[Formula, ...] = ()  # state-action-constraints (RDDL 2011)
    invariants: tuple[Formula, ...] = ()
    terminals: tuple[Formula, ...] = ()
    location: Location | None = field(default=None, compare=False)
    reward_location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class Init:
    """``name(args) = value;`` in non-fluents or init-state (``name(args);`` is true)."""

    fluent: str
    args: tuple[str, ...]
    value: object
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class NonFluentsAST:
    name: str
    domain: str | None
    objects: tuple[tuple[str, tuple[str, ...]], ...]
    values: tuple[Init, ...]
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class InstanceAST:
    name: str
    domain: str | None
    non_fluents: str | None
    objects: tuple[tuple[str, tuple[str, ...]], ...]  # RDDL 2018: objects in the instance
    nf_values: tuple[Init, ...]                     # RDDL 2018: non-fluents in the instance
    init_state: tuple[Init, ...]
    max_nondef_actions: int | None  # None: pos-inf
    horizon: int | None             # None: pos-inf
    discount: float
    terminate_when: Node | None = None
    location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class RDDLProgram:
    """What grounding needs: one domain, its instance and the non-fluents they name."""

    domain: DomainAST
    instance: InstanceAST
    non_fluents: NonFluentsAST | None
    readers: tuple[str, ...] = ()  # which parser read each file ("pyrddl", "pyRDDLGym")
