"""The static engine's builtins where it once differed from Prolog (found by test_prolog_swi.py)."""

from __future__ import annotations

import pytest

from symbio.compiler.ddc.prolog.engine import Engine, index_clauses
from symbio.compiler.ddc.prolog.reader import read_term, read_terms
from symbio.compiler.ddc.prolog.terms import to_text


def answers(goal: str, program: str = "") -> list[str]:
    """The text of ``goal`` under each solution, in order."""
    pairs = []
    for clause in read_terms(program, "kb.pl"):
        t = clause.term
        pairs.append((t.args[0], t.args[1]) if getattr(t, "functor", None) == ":-" else (t, read_term("true", "x")))
    engine = Engine(index_clauses(pairs))
    return [to_text(t) for t in engine.answers(read_term(goal, "goal.pl"))]


@pytest.mark.parametrize("expr, value", [
    ("integer(2.5)", "3"), ("integer(-2.5)", "-3"), ("integer(2.4)", "2"),
    ("round(2.5)", "3"), ("round(-2.5)", "-3"), ("round(0.49999999999999994)", "0"),
    ("round(123456789012345678901)", "123456789012345678901"),
])
def test_rounding_takes_halves_away_from_zero(expr, value):
    assert answers(f"X is {expr}") == [f"is({value},{expr})"]


def test_list_to_set_keeps_first_occurrences_in_order():
    assert answers("list_to_set([c, a, b, a, c, X, Y, X], L)") == ["list_to_set([c,a,b,a,c,X,Y,X],[c,a,b,X,Y])"]


def test_findall_copies_the_template_with_fresh_variables():
    [text] = answers("findall(f(X, Y), member(X, [1, 2]), L), L = [f(_, A), f(_, B)], A \\== B")
    assert text.startswith("(findall(f(X,Y),member(X,[1,2]),[f(1,")


def test_bagof_style_aggregates_copy_too():
    assert len(answers("aggregate_all(bag(Y-X), member(X, [1, 2]), [A-_, B-_]), A \\== B")) == 1
