"""The clause model: loading files with their includes, and classifying clauses."""

from __future__ import annotations

import os

import pytest

from symbio.compiler.ddc.program import (
    TRUE,
    BuiltinDecl,
    DetClause,
    DistClause,
    PrClause,
    Program,
    StaticClause,
    SymbioDefault,
    SymbioUndefined,
    Time,
    head_time,
    load_program,
    load_program_text,
    split_clause,
    split_time,
)
from symbio.compiler.ddc.prolog.reader import read_term
from symbio.compiler.ddc.prolog.terms import Atom, Number, Struct, Var
from symbio.errors import Location, ParseError, UsageError

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "reader")
SHIPPED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc")
SHIPPED_DOMAINS = sorted(f for f in os.listdir(SHIPPED) if f.endswith(".pl")) if os.path.isdir(SHIPPED) else []
PROGRAM = os.path.join(DATA, "program")


def t(text: str):
    return read_term(text, "t")


def only(text: str):
    program = load_program_text(text, "d.pl")
    assert len(program.clauses) == 1, program.clauses
    return program.clauses[0]


# ---------------------------------------------------------------------------
# Classification of each clause shape

def test_static_fact_and_rule():
    fact = only("person(robert).")
    assert fact == StaticClause(t("person(robert)"), TRUE) and fact.is_fact and fact.indicator == "person/1"
    rule = only("agent(N) :- object(N); robot(N).")
    assert isinstance(rule, StaticClause) and not rule.is_fact
    assert rule.head == t("agent(N)") and rule.body == t("object(N); robot(N)")
    assert only("run :- go.").head == Atom("run")


def test_builtin_declaration():
    assert only("builtin(person(_)).") == BuiltinDecl(Struct("person", (Var("_G1"),)))
    assert only("builtin(A \\= B).").pattern == t("A \\= B")
    assert isinstance(only("builtin(a, b)."), StaticClause)   # builtin/2 is an ordinary fact


@pytest.mark.parametrize("text, head, time, dist, body, arrow", [
    ("h:t+1 ~ val(1) := b.", "h", Time.NEXT, "val(1)", "b", ":="),
    ("located(X):t ~ finite([0.7:a, 0.3:b]) := p(X).", "located(X)", Time.NOW, "finite([0.7:a, 0.3:b])", "p(X)", ":="),
    ("h:0 ~ val(V) <- observation(h) ~= V.", "h", Time.INIT, "val(V)", "observation(h) ~= V", "<-"),
    ("h ~ uniform([a, b]).", "h", None, "uniform([a, b])", "true", None),
    ("h ~ bool(0.5) := q.", "h", None, "bool(0.5)", "q", ":="),
    ("reward:t ~ val(-50) := true.", "reward", Time.NOW, "val(-50)", "true", ":="),
    ("observation(o):t+1 ~ finite([1:_]) := true.", "observation(o)", Time.NEXT, "finite([1:_G1])", "true", ":="),
    ("h:t+1 ~ val(1).", "h", Time.NEXT, "val(1)", "true", None),
])
def test_distributional_clauses(text, head, time, dist, body, arrow):
    clause = only(text)
    assert isinstance(clause, DistClause)
    assert (clause.head, clause.time, clause.dist, clause.body, clause.arrow) == (t(head), time, t(dist), t(body), arrow)
    assert clause.loc == Location("d.pl", 1, 1) and clause.text == text[:-1]


def test_variable_head_template_is_indexed_under_none():
    program = load_program_text("Var:t+1 ~ val(Val) <- observation(Var) ~= Val.\n", "d.pl")
    clause = program.clauses[0]
    assert isinstance(clause, DistClause) and clause.head == Var("Var") and clause.time is Time.NEXT
    assert program.definitions(None) == (clause,)


@pytest.mark.parametrize("text, head, time, body, arrow", [
    ("stop:t := asked:t ~= (none, none).", "stop", Time.NOW, "asked:t ~= (none, none)", ":="),
    ("adm(action(A)):t := member(A, [u, d]).", "adm(action(A))", Time.NOW, "member(A, [u, d])", ":="),
    ("maxV(D, V):t := true.", "maxV(D, V)", Time.NOW, "true", ":="),
    ("done:t+1 <- action(stop).", "done", Time.NEXT, "action(stop)", "<-"),
    ("started:0.", "started", Time.INIT, "true", None),
    ("flag:t.", "flag", Time.NOW, "true", None),
    ("movement(-1) <- true.", "movement(-1)", None, "true", "<-"),
])
def test_deterministic_clauses(text, head, time, body, arrow):
    clause = only(text)
    assert isinstance(clause, DetClause)
    assert (clause.head, clause.time, clause.body, clause.arrow) == (t(head), time, t(body), arrow)


def test_pr_clause_keeps_the_classified_inner_clause():
    clause = only("h:t+1 ~ val(1) := b pr 2.")
    assert isinstance(clause, PrClause) and clause.priority == Number(2)
    assert clause.clause == DistClause(Atom("h"), Time.NEXT, t("val(1)"), Atom("b"), ":=")


def test_symbio_declarations_as_directives_and_facts():
    program = load_program_text(
        ":- symbio_default(asked, (none, none)).\nsymbio_default(near(_), false).\n"
        ":- symbio_undefined(located(_)).\n", "d.pl")
    default, fact_default, undefined = program.clauses
    assert default == SymbioDefault(Atom("asked"), t("(none, none)"))
    assert default.loc == Location("d.pl", 1, 4)
    assert isinstance(fact_default, SymbioDefault) and fact_default.value == Atom("false")
    assert undefined == SymbioUndefined(t("located(_G2)"))
    assert [d.action for d in program.directives] == ["declaration", "declaration"]


def test_symbio_declaration_with_wrong_arity_is_an_error():
    with pytest.raises(ParseError, match=r"symbio_default\(Pattern, Value\)") as info:
        load_program_text("\n:- symbio_default(asked).\n", "d.pl")
    assert info.value.location == Location("d.pl", 2, 4)


@pytest.mark.parametrize("text, col", [
    ("h:T ~ val(1).", 1), ("h:t+2 ~ val(1) := true.", 1), ("x(1) :- true.\nh:1 := true.", 1),
    ("p(a).\n  g(X):s ~ val(X).", 3),
])
def test_unsupported_time_tags(text, col):
    with pytest.raises(ParseError, match="unsupported time tag") as info:
        load_program_text(text, "d.pl")
    assert info.value.location.line == text.count("\n") + 1 and info.value.location.col == col


def test_impossible_heads():
    with pytest.raises(ParseError, match="clause head must be an atom or a compound") as info:
        load_program_text("a.\n3 :- true.\n", "d.pl")
    assert info.value.location == Location("d.pl", 2, 1)
    with pytest.raises(ParseError, match="head of a DDC clause"):
        load_program_text('"s" ~ val(1).', "d.pl")
    with pytest.raises(ParseError, match="clause head"):
        load_program_text("X.", "d.pl")


def test_distribution_written_with_prolog_arrow_is_static_with_a_note():
    program = load_program_text("h:t ~ val(1) :- b.\n", "d.pl")
    assert isinstance(program.clauses[0], StaticClause)
    assert any("Prolog rule for ~/2" in n and "d.pl:1:1" in n for n in program.notes)


def test_split_time_on_body_literals():
    assert split_time(t("x:t")) == (Atom("x"), Time.NOW)
    assert split_time(t("located(coke):t+1")) == (t("located(coke)"), Time.NEXT)
    assert split_time(t("h:0")) == (Atom("h"), Time.INIT)
    assert split_time(t("user:timestep(_)")) == (t("user:timestep(_G1)"), None)   # not a time tag
    assert split_time(t("a + 1")) == (t("a + 1"), None)
    assert split_time(t("h:t+1.0")) == (t("h:t+1.0"), None)
    with pytest.raises(ParseError):
        head_time(t("h:t+1.0"))
    assert str(Time.NEXT) == "t+1" and f"{Time.NOW}" == "t"
    assert (Time.INIT, Time.NOW, Time.NEXT) == ("0", "t", "t+1") and Time("t+1") is Time.NEXT


def test_split_clause():
    assert split_clause(t("a :- b")) == (":-", Atom("a"), Atom("b"))
    assert split_clause(t("a := b")) == (":=", Atom("a"), Atom("b"))
    assert split_clause(t("a <- b")) == ("<-", Atom("a"), Atom("b"))
    assert split_clause(t("a")) == (None, Atom("a"), TRUE)


# ---------------------------------------------------------------------------
# Directives

def test_directives_are_skipped_with_notes():
    program = load_program_text(
        ":- set_options(default), set_inference(backward(lazy)).\n:- dynamic foo/1.\n"
        ":- discontiguous bar/2.\n:- initialization(main).\n?- go.\n:- op(700, xfx, ===).\nx(a === b).\n", "d.pl")
    assert [d.action for d in program.directives] == ["skipped"] * 6 + ["op"]
    notes = "\n".join(program.notes)
    for text in ("d.pl:1:4: skipped directive `:- set_options(default)`", "d.pl:1:26: skipped directive",
                 "d.pl:2:4", "d.pl:3:4", "initialization(main)", "d.pl:5:4"):
        assert text in notes
    assert program.clauses == (StaticClause(Struct("x", (Struct("===", (Atom("a"), Atom("b"))),)), TRUE),)


def test_hype_helpers_are_noted_but_kept():
    program = load_program_text(
        "getparam(p) :- setparam(1, 2).\nmaxV(D, 100):t := true.\nplotV(x).\nscore(1).\npar(a, b).\nother(1).\n",
        "d.pl")
    assert program.helpers == ("getparam/1", "maxV/2", "plotV/1", "score/1", "par/2")
    assert len(program.definitions("maxV/2")) == 1 and isinstance(program.definitions("maxV/2")[0], DetClause)
    (note,) = [n for n in program.notes if "HYPE planner helpers" in n]
    assert "getparam/1 (d.pl:1:1)" in note and "maxV" in note and "other" not in note


# ---------------------------------------------------------------------------
# Loading files

def test_includes_keep_text_order_across_files_and_skip_libraries():
    main = os.path.join(PROGRAM, "main.pl")
    program = load_program(main)
    people = [c.head.args[0].name for c in program.static if c.indicator == "person/1"]
    assert people == ["robert", "lynda", "melanie", "lynda"]   # included twice: includes are textual
    assert [c.loc.file for c in program.definitions("person/1")] == [
        main, os.path.join(PROGRAM, "parts", "people.pl"), main, os.path.join(PROGRAM, "parts", "people.pl")]
    # an operator the included file declared holds for the rest of the includer
    check = program.definitions("check/1")[0]
    assert check.body == Struct("===", (Var("X"), Atom("robert")))
    assert program.files == (
        main, os.path.join(PROGRAM, "parts", "people.pl"), os.path.join(PROGRAM, "parts", "ops.pl"),
        os.path.join(PROGRAM, "lib", "helpers.pl"), os.path.join(PROGRAM, "parts", "people.pl"))
    actions = [d.action for d in program.directives]
    assert actions == ["library"] * 5 + ["skipped", "load", "load", "op", "load", "skipped", "loaded", "load",
                                        "skipped"]
    notes = "\n".join(program.notes)
    assert "HYPE library `planning`" in notes and "HYPE library `dcpf.pl`" in notes
    assert "HYPE library `lib/distributionalclause`" in notes and "HYPE library `sst`" in notes
    assert "library(planning)" in notes and "module(helpers" in notes
    assert [c.indicator for c in program.clauses].index("agent/1") > [c.indicator for c in program.clauses].index("check/1")


def test_missing_include_is_an_error_at_the_directive_naming_the_paths():
    path = os.path.join(PROGRAM, "missing_include.pl")
    with pytest.raises(ParseError) as info:
        load_program(path)
    err = info.value
    assert err.location == Location(path, 3, 4)
    absent = os.path.join(PROGRAM, "parts", "absent")
    assert f"cannot find `parts/absent` (looked for {absent} and {absent}.pl)" in err.message


def test_missing_module_is_an_error_too():
    path = os.path.join(PROGRAM, "missing_module.pl")
    with pytest.raises(ParseError, match="use_module: cannot find `nowhere/helpers`") as info:
        load_program(path)
    assert info.value.location == Location(path, 1, 4)


def test_include_cycle_is_an_error_at_the_closing_directive():
    a, b = os.path.join(PROGRAM, "cycle_a.pl"), os.path.join(PROGRAM, "cycle_b.pl")
    with pytest.raises(ParseError) as info:
        load_program(a)
    assert info.value.location == Location(b, 3, 4)
    assert info.value.message == f"include cycle: {a} -> {b} -> {a}"


def test_a_file_including_itself_is_a_cycle(tmp_path):
    path = tmp_path / "self.pl"
    path.write_text("x.\n:- include(self).\n")
    with pytest.raises(ParseError, match="include cycle") as info:
        load_program(str(path))
    assert info.value.location == Location(str(path), 2, 4)


def test_errors_inside_an_included_file_point_into_it():
    with pytest.raises(ParseError) as info:
        load_program(os.path.join(PROGRAM, "bad_in_include.pl"))
    assert info.value.location == Location(os.path.join(PROGRAM, "parts", "broken.pl"), 2, 10)


def test_relative_root_paths_give_relative_locations(monkeypatch):
    monkeypatch.chdir(PROGRAM)
    program = load_program("main.pl")
    assert program.files[:2] == ("main.pl", os.path.join("parts", "people.pl"))


def test_unreadable_root_file_is_a_usage_error(tmp_path):
    with pytest.raises(UsageError):
        load_program(str(tmp_path / "absent.pl"))
    bad = tmp_path / "latin1.pl"
    bad.write_bytes(b"a.\nb('\xc3\xa9', '\xe9').\n")
    with pytest.raises(ParseError, match="not UTF-8") as info:
        load_program(str(bad))
    assert info.value.location == Location(str(bad), 2, 9)   # columns count characters


def test_non_utf8_included_file_is_located(tmp_path):
    (tmp_path / "inc.pl").write_bytes(b"ok.\n\xff.\n")
    (tmp_path / "main.pl").write_text(":- include(inc).\n")
    with pytest.raises(ParseError, match="not UTF-8") as info:
        load_program(str(tmp_path / "main.pl"))
    assert info.value.location == Location(str(tmp_path / "inc.pl"), 2, 1)


def test_include_spec_must_name_a_file():
    with pytest.raises(ParseError, match="cannot read a file name") as info:
        load_program_text("a.\n:- include(f(x)).\n", os.path.join(PROGRAM, "x.pl"))
    assert info.value.location == Location(os.path.join(PROGRAM, "x.pl"), 2, 4)


def test_the_shipped_style_domain_classifies():
    program = load_program(os.path.join(DATA, "pickup.pl"))
    assert isinstance(program, Program)
    kinds = [type(c).__name__ for c in program.clauses]
    assert kinds.count("DistClause") == 16 and kinds.count("DetClause") == 7
    assert kinds.count("BuiltinDecl") == 4 and kinds.count("StaticClause") == 13
    rewards = [c for c in program.definitions("reward/0")]
    assert [c.dist for c in rewards][-1] == t("val(-50)") and all(c.time is Time.NOW for c in rewards)
    assert program.definitions("located/1")[0].time is Time.NEXT
    assert sum("skipped directive" in n for n in program.notes) == 4
    assert program.helpers == ("maxV/2", "getparam/1", "plotepisode/2")


def test_loading_twice_gives_equal_programs():
    path = os.path.join(PROGRAM, "main.pl")
    assert load_program(path) == load_program(path)


@pytest.mark.parametrize("name", SHIPPED_DOMAINS)
def test_shipped_domains_load_and_have_a_model(name):
    program = load_program(os.path.join(SHIPPED, name))
    assert program.clauses
    if program.distributional:   # a world file may hold only static facts
        assert any(c.time is Time.NEXT for c in program.distributional)
