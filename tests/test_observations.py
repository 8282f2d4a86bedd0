"""Observation files in HYPE's list form, as key: value lines, and as JSON."""

from __future__ import annotations

import os

import pytest

from symbio.compiler.ddc.observations import Observation, detect_format, parse_observations, read_observations
from symbio.compiler.ddc.prolog.reader import read_term
from symbio.compiler.ddc.prolog.terms import Atom, Number, String, Struct
from symbio.errors import Location, ParseError, UsageError

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "reader", "observations")
SCENARIOS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc", "scenarios")
SHIPPED = sorted(f for f in os.listdir(SCENARIOS) if f != "expected.json") if os.path.isdir(SCENARIOS) else []


def t(text: str):
    return read_term(text, "t")


def pairs(observations) -> list[tuple[str, str]]:
    from symbio.compiler.ddc.prolog.terms import to_text

    return [(to_text(o.key), to_text(o.value)) for o in observations]


def error_of(text: str) -> ParseError:
    with pytest.raises(ParseError) as info:
        parse_observations(text, "o.txt")
    return info.value


# ---------------------------------------------------------------------------
# The three formats

def test_hype_call_form_file():
    path = os.path.join(DATA, "call_form.pl")
    obs = read_observations(path)
    assert obs == (
        Observation(t("camera_tracker(mbot)"), Atom("sofa")),
        Observation(Atom("recv"), t("(none, none)")),
        Observation(t("located(coke)"), Atom("kitchen_table")),
        Observation(t("near(robert)"), Atom("true")),
    )
    assert [o.loc for o in obs] == [Location(path, 2, 2), Location(path, 3, 2), Location(path, 4, 2),
                                    Location(path, 5, 2)]


@pytest.mark.parametrize("text", [
    "[observation(a) ~= b, observation(c) ~= (x, y)]",
    "observation(a) ~= b, observation(c) ~= (x, y).",
    "observation(a) ~= b,\n  c ~= (x,y)",
    "# a comment line\n[a ~= b,\n c ~= (x, y)].\n",
])
def test_list_form_brackets_and_period_are_optional(text):
    assert pairs(parse_observations(text, "o.txt")) == [("a", "b"), ("c", "(x,y)")]


def test_empty_list_and_empty_file():
    assert parse_observations("[].", "o.txt") == ()
    assert parse_observations("", "o.txt") == ()
    assert parse_observations("# nothing yet\n\n", "o.txt") == ()


def test_key_value_lines_file():
    path = os.path.join(DATA, "robot.log")
    obs = read_observations(path)
    assert pairs(obs) == [("camera_tracker(mbot)", "sofa"), ("recv", "(none,none)"),
                          ("have_goal", "want(robert,coke)"), ("located(coke)", "kitchen_table"),
                          (":(clock,t)", ":(10,30)")]
    assert [o.loc.line for o in obs] == [2, 3, 6, 7, 8]
    assert obs[1].value.loc == Location(path, 3, 8)   # the value is located in the file
    assert obs[4].key == t("clock:t")                    # the colon followed by a space splits


@pytest.mark.parametrize("line, key, value", [
    ("a:b: c", "a:b", "c"),
    ("a: b:c", "a", "b:c"),
    ("located(coke):kitchen_table", "located(coke)", "kitchen_table"),
    ("f(a:b):c", "f(a:b)", "c"),
    ("g([x:y]): z", "g([x:y])", "z"),
    ("quoted(':'): 'x: y'", "quoted(':')", "'x: y'"),
    ("say: \"a: b\"", "say", '"a: b"'),
    ("  recv : (none, none).  % trailing comment", "recv", "(none, none)"),
    ("n: -3", "n", "-3"),
])
def test_key_value_split(line, key, value):
    (obs,) = parse_observations(line + "\n", "o.txt")
    assert (obs.key, obs.value) == (t(key), t(value))


def test_key_value_lines_with_crlf():
    obs = parse_observations("a: b\r\n\r\nc: d(e)\r\n", "o.txt")
    assert pairs(obs) == [("a", "b"), ("c", "d(e)")]
    assert obs[1].value.loc == Location("o.txt", 3, 4)


def test_json_file():
    path = os.path.join(DATA, "observations.json")
    obs = read_observations(path)
    assert obs == (
        Observation(t("camera_tracker(mbot)"), Atom("sofa")),
        Observation(Atom("recv"), t("(none, none)")),
        Observation(Atom("battery"), Number(0.75)),
        Observation(Atom("charging"), Atom("false")),
    )
    assert [o.loc for o in obs] == [Location(path, 2, 4), Location(path, 3, 4), Location(path, 4, 4),
                                    Location(path, 5, 4)]
    assert obs[0].value.loc == Location(path, 2, 28)


def test_json_strings_with_escapes_are_located_at_the_string():
    obs = parse_observations('{\n  "said": "\\"hello\\"",\n  "n": 3}', "o.json")
    assert obs[0].value == String("hello") and obs[0].value.loc == Location("o.json", 2, 11)
    assert obs[1].value == Number(3)


def test_detect_format():
    assert detect_format('  {"a": "b"}') == "json"
    assert detect_format("% c\n[a ~= b]") == "list"
    assert detect_format("# c\nobservation(a) ~= b") == "list"
    assert detect_format("a: b") == "lines"


# ---------------------------------------------------------------------------
# Errors

def test_list_item_that_is_not_an_observation():
    err = error_of("[a ~= b,\n  c = d]")
    assert err.location == Location("o.txt", 2, 3) and "observation(Key) ~= Value" in err.message


def test_list_with_a_tail():
    err = error_of("[a ~= b | T]")
    assert err.location == Location("o.txt", 1, 11) and "tail" in err.message


def test_list_syntax_error_has_its_location():
    err = error_of("[a ~= b,\n c ~= (d, e]")
    assert err.location == Location("o.txt", 2, 12)


@pytest.mark.parametrize("text, line, col, fragment", [
    ("a: b\n  no colon here\n", 2, 3, "expected `key: value`"),
    ("a: b\n: c\n", 2, 1, "missing key"),
    ("a: b\nc:   \n", 2, 2, "missing value"),
    ("a: b\nc: f(x\n", 2, 7, "unexpected end of file"),
    ("a: b\nc: f(x y)\n", 2, 8, "expected `,` or `)`"),
    ("a: b\nc: 'unterminated\n", 2, 4, "unterminated quoted atom"),
    ("a: b\nc d: e\n", 2, 3, "operator expected"),
])
def test_key_value_errors(text, line, col, fragment):
    err = error_of(text)
    assert (err.location.line, err.location.col) == (line, col), err
    assert fragment in err.message


@pytest.mark.parametrize("text, line, col, fragment", [
    ('{"a": "b",\n "c": }', 2, 7, "invalid JSON"),
    ('{"a": "b"\n "c": "d"}', 2, 2, "expected `,` or `}`"),
    ('{"a": "b",\n "c": ["d"]}', 2, 2, "must be a string of Prolog term text"),
    ('{"a": "b",\n "c": null}', 2, 2, "must be a string"),
    ('{"a": "b",\n "f(x": "d"}', 2, 6, "unexpected end of file"),
    ('{"a": "b",\n "c": "d e"}', 2, 10, "operator expected"),
    ('{"a": "b",\n "c\\t(": "d"}', 2, 2, "in the JSON string"),
    ('{"a": "b"} extra', 1, 12, "after the JSON object"),
    ('{1: "b"}', 1, 2, "expected a string key"),
])
def test_json_errors(text, line, col, fragment):
    err = error_of(text)
    assert (err.location.line, err.location.col) == (line, col), err
    assert fragment in err.message


@pytest.mark.parametrize("text, second", [
    ("[observation(recv) ~= a,\n observation(x) ~= b,\n recv ~= c]", 3),
    ("recv: a\nx: b\nrecv : c\n", 3),
    ('{"recv": "a",\n "x": "b",\n "recv": "c"}', 3),
    ("f(a, b): 1\nf(a,b): 2\n", 2),
])
def test_duplicate_keys_name_both_lines(text, second):
    err = error_of(text)
    assert err.location.line == second
    assert f"on lines 1 and {second}" in err.message and "duplicate observation" in err.message


def test_unreadable_file_is_a_usage_error(tmp_path):
    with pytest.raises(UsageError):
        read_observations(str(tmp_path / "absent.txt"))


def test_observations_are_values_with_locations_apart():
    a = parse_observations("x: f(y)", "one.txt")
    b = parse_observations("\n\n   x:   f(y)", "two.txt")
    assert a == b and a[0].loc != b[0].loc
    assert isinstance(a[0].value, Struct)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_read(name):
    observations = read_observations(os.path.join(SCENARIOS, name))
    assert observations and all(o.loc.line >= 1 for o in observations)
