"""``symbio new NAME``: a small working help-type domain for an author to edit.

:func:`create` writes, into the new folder ``NAME/``, a domain built on the
help library (DDC: ``NAME.pl`` with a copy of the library in ``help/``; RDDL:
``NAME.rddl``, the same model written by :mod:`.help_rddl`, with its start
as the instance), a scenario with a second start (``scenarios/second.txt``
or ``.rddl``) and ``test_NAME.py``, which asserts the action and Q value VI
chooses at both starts (solved when the folder is made, so the test passes as
written; an author who changes the domain updates it). The templates are
package data (``authoring/templates``). An existing ``NAME`` is never
touched: :class:`FolderExists` (exit 9).
"""

from __future__ import annotations

import os
import re
import shutil
import string
import tempfile
from dataclasses import dataclass

from ..errors import SymbioError, UsageError
from ..files import write_atomic
from .help_rddl import HELP_TYPES

TEMPLATES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "templates")
LIBRARY = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc", "help", "help.pl")
LANGUAGES = ("ddc", "rddl")


class FolderExists(SymbioError):
    """``symbio new`` would overwrite something: it never does."""

    exit_code = 9
    kind = "error"


@dataclass(frozen=True)
class Created:
    folder: str
    files: tuple[str, ...]          # relative to folder, in the order written
    start: tuple[str, float]        # VI's action and Q at the start
    second: tuple[str, float]       # ... and at the second start


def parse_help_types(text: str) -> tuple[str, ...]:
    """``replacement,information`` -> the help types, in the library's order; ``none`` or empty: none."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if items == ["none"]:
        return ()
    bad = [t for t in items if t not in HELP_TYPES]
    if bad:
        raise UsageError(f"--help-types: {bad[0]!r} is not a help type (choose from {', '.join(HELP_TYPES)}, or none)")
    return tuple(t for t in HELP_TYPES if t in items)


def _template(name: str) -> string.Template:
    with open(os.path.join(TEMPLATES, name), encoding="utf-8") as fh:
        return string.Template(fh.read())


def declarations(name: str, help_types: tuple[str, ...]) -> tuple[str, str]:
    """The DDC domain text and the second start's observations, for ``help_types``."""
    info, demo, rep = ("information" in help_types, "demonstration" in help_types, "replacement" in help_types)
    caps = []
    if info:
        caps += ["needs(goto(cup), where(cup)).            % the robot may not know where the cup is",
                 "uncertain(where(cup), [0.7:kitchen, 0.3:hall]).",
                 "capability(mbot, goto(cup), unknown, 0.3).  % searching",
                 "capability(mbot, goto(cup), kitchen, 0.9).",
                 "capability(mbot, goto(cup), hall, 0.8)."]
    else:
        caps += ["capability(mbot, goto(cup), 0.9)."]
    if demo:
        caps += ["skill(grasp).                             % a person can demonstrate it",
                 "uses(grasp(cup), grasp).",
                 "capability(mbot, grasp(cup), novice, 0.5).",
                 "capability(mbot, grasp(cup), taught, 0.9)."]
    else:
        caps += ["capability(mbot, grasp(cup), 0.5)."]
    if rep:
        caps += ["replaceable(grasp(cup)).                  % a person can grasp it for the robot",
                 "capability(bob, grasp(cup), 0.95).",
                 "capability(ann, grasp(cup), 0.9)."]
    offers = "\n".join(f"offers({t})." for t in help_types) or "% offers(replacement). offers(information). offers(demonstration)."
    priors = []
    observations = []
    if info:
        priors.append("known(where(cup)):0 ~ val(unknown).")
        observations.append("known(where(cup)): kitchen")
    if demo:
        priors.append("skill(grasp):0 ~ val(novice).")
        observations.append("skill(grasp): novice")
    observations += ["requests(ann): 0", "requests(bob): 0"]
    domain = _template("domain.pl.tmpl").substitute(
        name=name, help_types=", ".join(help_types) or "none", capabilities="\n".join(caps),
        offers=offers, priors="\n".join(priors) if priors else "% (no other state)")
    note = "and knows where it is" if info else "about to grasp it"
    second = _template("second.txt.tmpl").substitute(name=name, second_note=note,
                                                     observations="\n".join(observations))
    return domain, second


def _solve(path: str, instance: str | None = None, observations: str | None = None) -> tuple[str, float]:
    from ..backends import Problem, get_backend, settings_for, solve
    from ..compiler import DdcOptions, compile_file

    options = DdcOptions(observations=observations) if observations else None
    compiled = compile_file(path, instance, options) if options else compile_file(path, instance)
    backend = get_backend("vi")
    decision = solve(backend, Problem(compiled.model), settings_for(backend))
    return decision.action, float(decision.q[decision.action])


def create(folder: str, help_types: tuple[str, ...] = HELP_TYPES, language: str = "ddc") -> Created:
    """Write the new domain's folder; :class:`FolderExists` when ``folder`` exists."""
    if language not in LANGUAGES:
        raise UsageError(f"--language: {language!r} is not one of {', '.join(LANGUAGES)}")
    folder = folder.rstrip("/\\") or folder
    name = os.path.basename(folder)
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise UsageError(f"{name!r} cannot name a domain: use lower-case letters, digits and _, starting with a letter"
                         " (it becomes a Prolog atom and an RDDL name)")
    if os.path.lexists(folder):
        raise FolderExists(f"{folder} exists: symbio new writes only a new folder (remove it, or choose another NAME)")
    parent = os.path.dirname(os.path.abspath(folder))
    if not os.path.isdir(parent):
        raise UsageError(f"cannot create {folder}: {parent} is not a directory")
    domain, second = declarations(name, help_types)
    try:
        os.mkdir(folder)   # the claim: fails, never replaces, when folder exists
    except FileExistsError:
        raise FolderExists(f"{folder} exists: symbio new writes only a new folder") from None
    except OSError as exc:
        raise UsageError(f"cannot create {folder}: {exc.strerror}") from None
    try:
        return _fill(folder, name, help_types, language, domain, second)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)   # ours: made above; no half-made domain stays
        raise


def _fill(folder: str, name: str, help_types: tuple[str, ...], language: str, domain: str, second: str) -> Created:
    files: list[str] = []

    def put(rel: str, text: str) -> str:
        path = os.path.join(folder, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_atomic(path, text)
        files.append(rel)
        return path

    if language == "ddc":
        with open(LIBRARY, encoding="utf-8") as fh:
            put(os.path.join("help", "help.pl"), fh.read())
        main = put(f"{name}.pl", domain)
        obs = put(os.path.join("scenarios", "second.txt"), second)
        start = _solve(main)
        other = _solve(main, observations=obs)
        start_args = f'"{name}.pl"'
        second_args = f'"{name}.pl", "--observations", "scenarios/second.txt"'
    else:
        from .help_rddl import read_declarations, render_domain, render_instance, start_state

        with tempfile.TemporaryDirectory(prefix="symbio-new-") as scratch:
            # the declarations, compiled once to give the RDDL and its start states
            os.makedirs(os.path.join(scratch, "help"))
            shutil.copyfile(LIBRARY, os.path.join(scratch, "help", "help.pl"))
            decl_path = os.path.join(scratch, f"{name}.pl")
            write_atomic(decl_path, domain)
            obs_path = os.path.join(scratch, "second.txt")
            write_atomic(obs_path, second)
            decl = read_declarations(decl_path)
            first_state, second_state = start_state(decl_path, None), start_state(decl_path, obs_path)
        header = (f"// {name}: a help-type domain made by `symbio new`\n"
                  f"// (help types: {', '.join(help_types) or 'none'}): the help library's model\n"
                  f"// (symbio.authoring.help_rddl) in RDDL; its start state is the instance at\n"
                  f"// the end. The robot fetches a cup for Ann. Edit it, then:\n"
                  f"//     symbio solve {name}.rddl\n"
                  f"//     symbio solve {name}.rddl scenarios/second.rddl\n"
                  f"//     pytest test_{name}.py   (update its expected actions)\n")
        text = render_domain(decl, header=header) + "\n" + render_instance(
            decl, f"{name}_start", first_state, "the start state", generated=False)
        main = put(f"{name}.rddl", text)
        inst = put(os.path.join("scenarios", "second.rddl"), render_instance(
            decl, f"{name}_second", second_state, "a second start: the robot reached the cup", generated=False))
        start = _solve(main)
        other = _solve(main, instance=inst)
        start_args = f'"{name}.rddl"'
        second_args = f'"{name}.rddl", "scenarios/second.rddl"'
    put(f"test_{name}.py", _template("test.py.tmpl").substitute(
        name=name, start_args=start_args, second_args=second_args,
        start_action=repr(start[0]), start_q=f"{start[1]:.10f}",
        second_action=repr(other[0]), second_q=f"{other[1]:.10f}"))
    return Created(folder, tuple(files), start, other)
