"""The checks of a model that need its expressions compiled and evaluated.

:func:`symbio.compiler.ir.validate.validate` checks the IR's structure;
this adds what only evaluation shows: a term used as a number (every
expression is compiled once), and a non-terminal initial state where no
action is applicable. ``compile_file`` runs both, in that order.
"""

from __future__ import annotations

import numpy as np

from ...errors import Location, ModelError
from ..ir.model import UNDEF, Model
from .evaluate import Batch, Compiler, Tables, full
from .flatten import describe_values


def check_evaluable(model: Model) -> Model:
    """Raise :class:`ModelError` where an expression cannot be evaluated or no action applies; return ``model``."""
    _check_types(model)
    _check_applicable(model)
    return model


def _check_types(m: Model) -> None:
    """Compile every expression once: catches terms used as numbers."""
    compiler = Compiler(Tables(m))
    for a in m.actions:
        _compile(compiler.bool_fn, a.precondition, a.source)
    for cpd in m.interm_cpds + m.next_cpds:
        for r in cpd.rules:
            _compile(compiler.bool_fn, r.condition, r.source)
            for o in r.dist.outcomes:
                _compile(compiler.num_fn, o.prob, r.source)
                _compile(compiler.compile, o.value, r.source)
    for reward in (m.reward, m.terminal_reward):
        for t in reward.terms:
            _compile(compiler.bool_fn, t.condition, t.source)
            _compile(compiler.num_fn, t.value, t.source)


def _compile(fn, e, source: Location | None) -> None:
    try:
        fn(e)
    except ModelError as exc:
        raise ModelError(exc.message, exc.location or source) from None


def _check_applicable(m: Model) -> None:
    compiler = Compiler(Tables(m))
    rows = np.array(
        [[len(v.domain) if x is UNDEF else v.domain.index(x) for v, x in zip(m.state_vars, i.values)] for i in m.initial],
        dtype=np.int64,
    ).reshape(len(m.initial), len(m.state_vars))
    batch = Batch(rows)
    terminal = full(compiler.bool_fn(m.terminal)(batch), batch.n, bool)
    any_app = np.zeros(batch.n, dtype=bool)
    for a in m.actions:  # the action's own values, broadcast to every row
        row = Batch(rows, np.array([a.assignment], dtype=np.int64).reshape(1, len(m.action_vars)))
        any_app |= full(compiler.bool_fn(a.precondition)(row), batch.n, bool)
        if any_app.all():
            break
    bad = np.flatnonzero(~terminal & ~any_app)
    if bad.size:
        raise ModelError(f"no action is applicable in the initial state {describe_values(m, rows[bad[0]])}")
