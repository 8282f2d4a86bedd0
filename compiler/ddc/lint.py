"""Warnings for clauses HYPE users write that do not mean what they look like.

Each is a warning at the clause's line, on by default (the CLI prints the
front end's warnings like the others):

* a negated head, ``\\+(action_performed:0) <- true.``: Prolog cannot define
  ``\\+/1``, and DDC has no negative facts; a variable no clause sets is
  already undefined, so ``\\+ action_performed:t`` holds without it;
* ``~=`` as the arrow of a clause head, ``nothing(no_object):t ~= val(Yes) <- ...``:
  ``~=`` tests a value in a body; a distributional clause is ``Head ~ val(V)``;
* ``reward:t+1 ~ ...``: HYPE reads the reward of step t as ``reward:t``;
* a model in which no reward clause can ever fire from the given start
  (relaxed reachability): every Q-value is 0, so any action is as good as
  another, and planning on it is meaningless.
"""

from __future__ import annotations

from .program import DetClause, DistClause, PrClause, Time, split_time
from .prolog.terms import Struct, to_text


def _shown(t) -> str:
    """A term as DDC writes it: ``h:t``, ``h:t+1``, ``h:0`` for timed ones."""
    inner, time = split_time(t)
    return f"{to_text(inner)}:{time}" if time is not None else to_text(t)


def _negated_head(head) -> bool:
    return isinstance(head, Struct) and head.functor in ("\\+", "not") and len(head.args) == 1


def _value_test_head(head) -> bool:
    return isinstance(head, Struct) and head.functor == "~=" and len(head.args) == 2


def misread_clause(clause) -> str | None:
    """The warning for a clause read as something other than it looks like, else None."""
    if isinstance(clause, PrClause):
        clause = clause.clause
    if isinstance(clause, DetClause) and clause.time is None:
        head = clause.head
        if _negated_head(head):
            inner = head.args[0]
            var, time = split_time(inner)
            what = to_text(var) if time is not None else to_text(inner)
            return (f"`\\+ {_shown(inner)}` is a negated head, which DDC cannot define (no negative facts in"
                    f" Prolog): the clause is ignored. A variable no clause sets is undefined, so"
                    f" `\\+ {what}:t` already holds; leave the clause out")
        if _value_test_head(head):
            lhs, dist = head.args
            return (f"`~=` is not a DDC clause operator: `{_shown(lhs)} ~= {to_text(dist)}` tests a value"
                    f" (in a body), so the clause defines nothing and is ignored; a distributional clause is"
                    f" `{_shown(lhs)} ~ {to_text(dist)}`")
    if isinstance(clause, DistClause) and clause.time is Time.NEXT and clause.indicator == "reward/0":
        return ("HYPE reads the reward of a step as reward:t; this reward:t+1 clause is taken as the reward"
                " of step t (from step t's values), which is what reward:t says: write reward:t")
    return None


def misread_clauses(program) -> list[str]:
    """A warning at each misread clause of ``program``, in text order."""
    out = []
    for clause in program.clauses:
        message = misread_clause(clause)
        if message is not None:
            out.append(f"{clause.loc}: {message}")
    return out


def no_reward_warning(model, rules) -> str | None:
    """The warning for a model whose reward is 0 wherever it can be reached from the start.

    The reward's terms are the ground reward instances whose bodies can hold
    (relaxed reachability): when none of them pays anything but 0, every
    Q-value is 0 from the given start.
    """
    from .rules import REWARD

    if any(not _is_zero(t.value) for t in model.reward.terms):
        return None
    written = [r for r in rules if r.kind == REWARD]
    where = f"{written[0].loc}: " if written else (f"{model.sources[0]}: " if model.sources else "")
    if not written:
        return f"{where}the domain has no reward:t clause: every Q-value is 0, so planning cannot prefer any action"
    return (f"{where}no reward clause pays anything but 0 from the given start (no body that pays can hold"
            " in a reachable state): every Q-value is 0, so planning cannot prefer any action;"
            " check the reward bodies against the observations")


def _is_zero(value) -> bool:
    from ..ir.expr import Const

    return isinstance(value, Const) and not isinstance(value.value, bool) \
        and isinstance(value.value, (int, float)) and value.value == 0
