"""Prolog operators: the table the reader parses with, and ``op/3``.

:class:`OperatorTable` holds prefix, infix and postfix definitions;
:meth:`OperatorTable.ddc` is the default for DDC files (ISO, the usual SWI/YAP
declaration operators, and DDC's ``:=``, ``<-``, ``~``, ``~=``, ``pr`` and
``:`` at 200 xfy so ``h:t+1`` is ``(h:t)+1``). :func:`apply_op_directive`
applies the ``op/3`` goals of a directive to a table, as the reader does
between clauses.
"""

from __future__ import annotations

from ....errors import ParseError
from .terms import Atom, Number, Struct, Term

PREFIX_TYPES = ("fy", "fx")
INFIX_TYPES = ("xfx", "xfy", "yfx")
POSTFIX_TYPES = ("xf", "yf")
OP_TYPES = PREFIX_TYPES + INFIX_TYPES + POSTFIX_TYPES

_ISO_AND_COMMON = (
    (1200, "xfx", (":-", "-->")),
    (1200, "fx", (":-", "?-")),
    (1150, "fx", ("dynamic", "discontiguous", "initialization", "meta_predicate",
                  "module_transparent", "multifile", "public", "thread_local", "table")),
    (1100, "xfy", (";", "|")),
    (1050, "xfy", ("->", "*->")),
    (1000, "xfy", (",",)),
    (900, "fy", ("\\+",)),
    (600, "xfy", (":",)),
    (700, "xfx", ("=", "\\=", "==", "\\==", "@<", "@>", "@=<", "@>=", "=..", "is",
                  "=:=", "=\\=", "<", ">", "=<", ">=", "=@=", "\\=@=")),
    (500, "yfx", ("+", "-", "/\\", "\\/", "xor")),
    (400, "yfx", ("*", "/", "//", "rem", "mod", "div", "<<", ">>")),
    (200, "xfx", ("**",)),
    (200, "xfy", ("^",)),
    (200, "fy", ("-", "+", "\\")),
    (1, "fx", ("$",)),
)

# DDC's operators (docs: /work/shared/DDC.md, section 1). `:` replaces ISO's 600.
_DDC = (
    (1100, "xfx", (":=", "<-")),
    (1101, "xfx", ("pr",)),
    (690, "xfx", ("~",)),
    (681, "xfx", ("~=",)),
    (200, "xfy", (":",)),
)


class OperatorTable:
    """Prefix, infix and postfix operator definitions, by name.

    Each entry keeps the maximum priorities of the operator's arguments, which
    is all the parser needs: ``prefix[name] = (priority, type, arg_max)``,
    ``infix[name] = (priority, type, left_max, right_max)``,
    ``postfix[name] = (priority, type, left_max)``. The table is mutable (an
    ``op/3`` directive changes it); :meth:`copy` before sharing.

    ``OperatorTable()`` is the DDC default table; ``OperatorTable(())`` is
    empty; ``definitions`` are ``(priority, type, names)`` triples.
    """

    __slots__ = ("prefix", "infix", "postfix")

    def __init__(self, definitions=None):
        if definitions is None:
            definitions = _ISO_AND_COMMON + _DDC
        self.prefix: dict[str, tuple[int, str, int]] = {}
        self.infix: dict[str, tuple[int, str, int, int]] = {}
        self.postfix: dict[str, tuple[int, str, int]] = {}
        for priority, kind, names in definitions:
            for name in names:
                self.add(priority, kind, name)

    @classmethod
    def iso(cls) -> "OperatorTable":
        """The ISO table plus the declaration operators SWI and YAP predefine."""
        return cls(_ISO_AND_COMMON)

    @classmethod
    def ddc(cls) -> "OperatorTable":
        """The default for DDC files: :meth:`iso` with DDC's operators on top."""
        return cls(_ISO_AND_COMMON + _DDC)

    def copy(self) -> "OperatorTable":
        new = OperatorTable(())
        new.prefix = dict(self.prefix)
        new.infix = dict(self.infix)
        new.postfix = dict(self.postfix)
        return new

    def add(self, priority: int, kind: str, name: str) -> None:
        """Define (or, with priority 0, remove) one operator, as ``op/3`` does."""
        if not isinstance(priority, int) or not 0 <= priority <= 1200:
            raise ValueError(f"operator priority must be an integer in 0..1200, not {priority!r}")
        if kind not in OP_TYPES:
            raise ValueError(f"operator type must be one of {', '.join(OP_TYPES)}, not {kind!r}")
        if kind in PREFIX_TYPES:
            table = self.prefix
            entry = (priority, kind, priority if kind == "fy" else priority - 1)
        elif kind in INFIX_TYPES:
            table = self.infix
            left = priority if kind == "yfx" else priority - 1
            right = priority if kind == "xfy" else priority - 1
            entry = (priority, kind, left, right)
        else:
            table = self.postfix
            entry = (priority, kind, priority if kind == "yf" else priority - 1)
        if priority == 0:
            table.pop(name, None)
        else:
            table[name] = entry

    def definitions(self, name: str) -> list[tuple[int, str]]:
        """Every ``(priority, type)`` of ``name``, prefix first."""
        out = []
        for table in (self.prefix, self.infix, self.postfix):
            if name in table:
                out.append(table[name][:2])
        return out

    def is_op(self, name: str) -> bool:
        return name in self.prefix or name in self.infix or name in self.postfix



def apply_op_directive(goal: Term, ops: OperatorTable) -> bool:
    """Apply every ``op(P, T, Names)`` of a directive's goal (a conjunction) to ``ops``.

    Returns whether the goal held an ``op/3``; raises ParseError (located at
    the ``op`` term) when one is malformed.
    """
    found = False
    for g in _conjunction(goal):
        if not (isinstance(g, Struct) and g.functor == "op" and g.arity == 3):
            continue
        found = True
        priority, kind, names = g.args
        if not isinstance(priority, Number) or not isinstance(priority.value, int):
            raise ParseError("op/3: the priority must be an integer 0..1200", g.loc)
        if not isinstance(kind, Atom):
            raise ParseError("op/3: the type must be an atom such as xfx", g.loc)
        for name in _op_names(names, g):
            if name == "," or name == "|" and priority.value < 1001 and priority.value != 0:
                raise ParseError(f"op/3: `{name}` cannot be given priority {priority.value}", g.loc)
            try:
                ops.add(priority.value, kind.name, name)
            except ValueError as exc:
                raise ParseError(f"op/3: {exc}", g.loc) from None
    return found


def _op_names(names: Term, directive: Struct) -> list[str]:
    if isinstance(names, Atom) and names.name != "[]":
        return [names.name]
    out = []
    t = names
    while isinstance(t, Struct) and t.functor == "." and t.arity == 2:
        if not isinstance(t.args[0], Atom):
            raise ParseError("op/3: operator names must be atoms", directive.loc)
        out.append(t.args[0].name)
        t = t.args[1]
    if not (isinstance(t, Atom) and t.name == "[]"):
        raise ParseError("op/3: the names must be an atom or a list of atoms", directive.loc)
    return out


def _conjunction(t: Term) -> list[Term]:
    out = []
    while isinstance(t, Struct) and t.functor == "," and t.arity == 2:
        out.append(t.args[0])
        t = t.args[1]
    out.append(t)
    return out
