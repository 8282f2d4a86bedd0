"""The ``order`` phase: intermediates and next-state variables in dependency order.

The IR evaluates intermediate fluents in their order, each reading only those
before it, and next-state variables likewise (a cpf may read another fluent's
next value). :func:`order_variables` sorts both topologically, intermediates
by their declared ``level`` first, and refuses a cycle. The result,
:class:`Order`, renumbers every expression built on the universe's indices
to the new ones.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from collections.abc import Mapping

from ...errors import GroundingError
from ..ir.expr import Const, Expr, Layer, Ref, refs
from .cpfs import CpfRules, Cpfs
from .ground import Universe


@dataclass(frozen=True, slots=True)
class Order:
    """The order of the intermediate and state variables, as universe indices in their new places.

    ``new_index`` maps each layer to ``old index -> new index``; it is
    ``None`` when both orders are the universe's own.
    """

    interm_order: tuple[int, ...]
    state_order: tuple[int, ...]
    new_index: Mapping[Layer, Mapping[int, int]] | None

    def renumber(self, e: Expr) -> Expr:
        """``e`` with its intermediate, current and next-state references in the new order."""
        return e if self.new_index is None else _renumber(e, self.new_index)


def order_variables(u: Universe, cpfs: Cpfs) -> Order:
    """The dependency order of ``u``'s intermediate and next-state variables, read off their cpfs."""
    interm_deps = [_deps(r, Layer.INTERM) for r in cpfs.interm_rules]
    state_deps = [_deps(r, Layer.NEXT) if r else set() for r in cpfs.state_rules]
    levels = [(g.decl.level or 1) for g in u.interm]
    interm_order = _topological(len(u.interm), interm_deps, [str(g) for g in u.interm],
                                key=lambda i: (levels[i], i), what="intermediate fluents")
    state_order = _topological(len(u.state), state_deps, [str(g) + "'" for g in u.state],
                               key=lambda i: i, what="next-state fluents")
    if interm_order == list(range(len(interm_order))) and state_order == list(range(len(state_order))):
        return Order(tuple(interm_order), tuple(state_order), None)
    new_interm = MappingProxyType({old: new for new, old in enumerate(interm_order)})
    new_state = MappingProxyType({old: new for new, old in enumerate(state_order)})
    new_index = MappingProxyType({Layer.INTERM: new_interm, Layer.CUR: new_state, Layer.NEXT: new_state})
    return Order(tuple(interm_order), tuple(state_order), new_index)


def _deps(got: CpfRules, layer: Layer) -> set[int]:
    """The indices of the ``layer`` variables a decision list reads."""
    out = set()
    for c, m in got.rules:
        for e in (c, *(x for pv in m for x in pv)):
            out.update(r.index for r in refs(e) if r.layer is layer)
    return out


def _topological(n: int, deps: list[set[int]], names: list[str], key, what: str) -> list[int]:
    """Indices in an order where every variable comes after those it reads (stable by ``key``)."""
    order, placed = [], set()
    pending = sorted(range(n), key=key)
    while pending:
        progress = False
        rest = []
        for i in pending:
            if deps[i] - {i} <= placed:
                order.append(i)
                placed.add(i)
                progress = True
            else:
                rest.append(i)
        if not progress:
            cycle = ", ".join(names[i] for i in rest[:4])
            raise GroundingError(f"the {what} {cycle} depend on each other in a cycle")
        pending = rest
    return order


def _renumber(e: Expr, maps: Mapping[Layer, Mapping[int, int]]) -> Expr:
    """``e`` with every ``Ref`` renumbered by ``maps[layer]``."""
    if isinstance(e, Ref):
        m = maps.get(e.layer)
        return e if m is None else Ref(e.layer, m[e.index])
    if isinstance(e, Const):
        return e
    changes = {}
    for f in dataclasses.fields(e):
        v = getattr(e, f.name)
        if isinstance(v, tuple):
            changes[f.name] = tuple(_renumber(x, maps) for x in v)
        elif hasattr(v, "__dataclass_fields__"):
            changes[f.name] = _renumber(v, maps)
    return dataclasses.replace(e, **changes)
