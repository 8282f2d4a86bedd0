"""The IR: exact JSON round trip, determinism, and the validator's errors."""

from __future__ import annotations

import dataclasses

import pytest

from symbio.compiler.ir import json_form as ir_json
from symbio.compiler.ir.expr import TRUE, Const, Layer, Ref, eq
from symbio.compiler.ir.model import CPD, UNDEF, Categorical, Default, DefaultKind, InitialState, Outcome, Rule
from symbio.compiler.ir.values import Compound, format_value, tuple_term
from symbio.compiler import validate_model as validate
from symbio.errors import Location, ModelError
from symbio.testing import random_model

from models import corridor


def test_json_round_trip_is_identical():
    for model in (corridor(), random_model(30, 3, seed=4, terminal_fraction=0.2, inapplicable_fraction=0.3)):
        text = ir_json.dumps(model)
        back = ir_json.loads(text)
        assert back == model
        assert ir_json.dumps(back) == text


def test_round_trip_keeps_locations_terms_and_undef():
    m = corridor()
    loc = Location("mission.pl", 12, 5)
    term = Compound("want", ("robert", "coke"))
    pos = dataclasses.replace(m.state_vars[0], domain=("a", "b", "goal", term, tuple_term("coke", "lynda")), source=loc)
    cpd = CPD(m.next_cpds[0].rules, Default(DefaultKind.UNDEF, source=loc))
    m = dataclasses.replace(m, state_vars=(pos,), next_cpds=(cpd,), initial=(InitialState(1.0, (UNDEF,)),))
    back = ir_json.loads(ir_json.dumps(m))
    assert back == m
    assert back.state_vars[0].source == loc
    assert back.next_cpds[0].default.source == loc
    assert back.initial[0].values == (UNDEF,)
    assert format_value(back.state_vars[0].domain[4]) == "(coke,lynda)"
    assert format_value(term) == "want(robert,coke)"


def _with_rules(model, rules):
    return dataclasses.replace(model, next_cpds=(CPD(tuple(rules), model.next_cpds[0].default),))


def test_validator_rejects_a_distribution_not_summing_to_one():
    m = corridor()
    bad = Rule(eq(Ref(Layer.ACTION, 0), "move"),
               Categorical((Outcome(Const(0.5), Const("b")), Outcome(Const(0.4), Const("a")))),
               Location("d.pl", 7, 1))
    with pytest.raises(ModelError) as err:
        validate(_with_rules(m, [bad]))
    assert "sum to" in err.value.message
    assert str(err.value.location) == "d.pl:7:1"


def test_validator_rejects_unknown_values_and_variables():
    m = corridor()
    typo = Rule(eq(Ref(Layer.CUR, 0), "kitchen"), Categorical((Outcome(Const(1.0), Const("b")),)), Location("d.pl", 3, 2))
    with pytest.raises(ModelError, match="kitchen.*not one of its values"):
        validate(_with_rules(m, [typo]))
    ghost = Rule(eq(Ref(Layer.CUR, 5), "a"), Categorical((Outcome(Const(1.0), Const("b")),)))
    with pytest.raises(ModelError, match="does not exist"):
        validate(_with_rules(m, [ghost]))
    out = Rule(TRUE, Categorical((Outcome(Const(1.0), Const("sofa")),)))
    with pytest.raises(ModelError, match="sofa.*not in its domain"):
        validate(_with_rules(m, [out]))


def test_validator_rejects_reading_a_next_value_decided_later():
    m = corridor()
    rule = Rule(eq(Ref(Layer.NEXT, 0), "a"), Categorical((Outcome(Const(1.0), Const("b")),)))
    with pytest.raises(ModelError, match="decided later"):
        validate(_with_rules(m, [rule]))


def test_validator_requires_a_complete_initial_state_and_an_applicable_action():
    m = corridor()
    with pytest.raises(ModelError, match="incomplete: pos has no value"):
        validate(dataclasses.replace(m, initial=(InitialState(1.0, (UNDEF,)),)))
    blocked = tuple(dataclasses.replace(a, precondition=Const(False)) for a in m.actions)
    with pytest.raises(ModelError, match="no action is applicable"):
        validate(dataclasses.replace(m, actions=blocked))
    with pytest.raises(ModelError, match="sum to 1"):
        validate(dataclasses.replace(m, initial=(InitialState(0.5, ("a",)),)))


def test_persist_is_not_allowed_for_an_intermediate():
    from symbio.compiler.ir.model import Variable, VarType

    m = corridor()
    m = dataclasses.replace(
        m,
        interm_vars=(Variable("effect", ("ok", "fail"), VarType.ENUM),),
        interm_cpds=(CPD((), Default(DefaultKind.PERSIST)),),
    )
    with pytest.raises(ModelError, match="cannot persist"):
        validate(m)


def test_malformed_ir_file_is_a_model_error():
    with pytest.raises(ModelError, match="not a symbio IR file"):
        ir_json.loads('{"format": "other"}', "x.json")
