"""The Prolog syntax tree the DDC reader produces: terms that know where they are.

Every node carries its :class:`~symbio.errors.Location` (file:line:col of its
first character); locations never take part in equality, so two readings of
the same text compare equal. Lists are ``'.'(Head, Tail)`` ending in the atom
``[]``; ``{X}`` is ``'{}'(X)``; the tuple ``(a, b)`` is ``','(a, b)``; a
negative numeric literal is a :class:`Number`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ....errors import Location

NOWHERE = Location("<unknown>")


@dataclass(frozen=True, slots=True)
class Term:
    """Base class of syntax-tree nodes."""


@dataclass(frozen=True, slots=True)
class Atom(Term):
    name: str
    loc: Location = field(default=NOWHERE, compare=False, repr=False)

    def __str__(self) -> str:
        from ...ir.values import format_atom

        return format_atom(self.name)


@dataclass(frozen=True, slots=True)
class Var(Term):
    """A logic variable. Each anonymous ``_`` gets a fresh name ``_G<n>``."""

    name: str
    loc: Location = field(default=NOWHERE, compare=False, repr=False)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, slots=True)
class Number(Term):
    value: int | float
    loc: Location = field(default=NOWHERE, compare=False, repr=False)

    def __str__(self) -> str:
        return repr(self.value)


@dataclass(frozen=True, slots=True)
class String(Term):
    """A double-quoted string (kept as text, not a code list)."""

    value: str
    loc: Location = field(default=NOWHERE, compare=False, repr=False)

    def __str__(self) -> str:
        return '"' + self.value.replace("\\", "\\\\").replace('"', '\\"') + '"'


@dataclass(frozen=True, slots=True)
class Struct(Term):
    """A compound term ``functor(args...)``."""

    functor: str
    args: tuple[Term, ...]
    loc: Location = field(default=NOWHERE, compare=False, repr=False)

    @property
    def arity(self) -> int:
        return len(self.args)

    @property
    def indicator(self) -> str:
        return f"{self.functor}/{len(self.args)}"

    def __str__(self) -> str:
        return to_text(self)


def indicator(t: Term) -> str | None:
    """``name/arity`` of an atom or compound, else None."""
    if isinstance(t, Atom):
        return f"{t.name}/0"
    if isinstance(t, Struct):
        return t.indicator
    return None


def location(t: Term) -> Location:
    return getattr(t, "loc", NOWHERE)


def list_items(t: Term, deref=None) -> tuple[list[Term], Term]:
    """The items of a (possibly partial) list and its tail (``[]`` when proper).

    ``deref`` (an :class:`~.engine.Env`'s) follows bound variables along the
    list, so the engine walks lists under its bindings with the same helper.
    """
    items = []
    if deref is None:
        while isinstance(t, Struct) and t.functor == "." and len(t.args) == 2:
            items.append(t.args[0])
            t = t.args[1]
        return items, t
    t = deref(t)
    while isinstance(t, Struct) and t.functor == "." and len(t.args) == 2:
        items.append(t.args[0])
        t = deref(t.args[1])
    return items, t


def proper_list(t: Term, deref=None) -> list[Term] | None:
    """The items of a proper list, or None for a partial list or a non-list."""
    items, tail = list_items(t, deref)
    if isinstance(tail, Atom) and tail.name == "[]":
        return items
    return None


def is_proper_list(t: Term) -> bool:
    return proper_list(t) is not None


def make_list(items, tail: Term | None = None, loc: Location = NOWHERE) -> Term:
    """The list of ``items`` ending in ``tail`` (default ``[]``), its cells located at ``loc``.

    A list the engine builds at run time has no place in the source; the
    reader locates the cells of a list it reads itself (at their items).
    """
    out = tail if tail is not None else Atom("[]", loc)
    for item in reversed(list(items)):
        out = Struct(".", (item, out), loc)
    return out


def conjuncts(t: Term) -> list[Term]:
    """``(a, b, c)`` as [a, b, c]; ``true`` as []."""
    out = []
    while isinstance(t, Struct) and t.functor == "," and len(t.args) == 2:
        out.extend(conjuncts(t.args[0]))
        t = t.args[1]
    if not (isinstance(t, Atom) and t.name == "true"):
        out.append(t)
    return out


def variables(t: Term) -> list[str]:
    """Names of the variables of ``t`` in first-occurrence order."""
    seen: dict[str, None] = {}
    stack = [t]
    while stack:
        x = stack.pop()
        if isinstance(x, Var):
            seen.setdefault(x.name, None)
        elif isinstance(x, Struct):
            stack.extend(reversed(x.args))
    return list(seen)


def to_text(t: Term) -> str:
    """Canonical-ish text of a term (for messages; operators in prefix form)."""
    if isinstance(t, Struct):
        if t.functor == "." and len(t.args) == 2:
            items, tail = list_items(t)
            inner = ",".join(to_text(i) for i in items)
            if not (isinstance(tail, Atom) and tail.name == "[]"):
                inner += "|" + to_text(tail)
            return "[" + inner + "]"
        if t.functor == "," and len(t.args) == 2:
            items = []
            while isinstance(t, Struct) and t.functor == "," and len(t.args) == 2:
                items.append(t.args[0])
                t = t.args[1]
            items.append(t)
            return "(" + ",".join(to_text(i) for i in items) + ")"
        from ...ir.values import format_atom

        return format_atom(t.functor) + "(" + ",".join(to_text(a) for a in t.args) + ")"
    return str(t)
