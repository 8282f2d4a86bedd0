"""The ``symbio`` command line: a thin layer over the compiler and the backends.

Exit codes: 0 ok, 1 internal error, 2 usage, 3 parse, 4 grounding, 5 model
(validation), 6 solver, 7 a resource limit. A user's mistake prints
``file:line:col: kind: message`` and never a Python traceback.
"""

from __future__ import annotations

import functools
import json
import os
import stat
import sys
import tempfile
import time

import click

from . import __version__
from .errors import SymbioError, UsageError

EXIT_INTERNAL = 1


def _fail(err: SymbioError):
    click.echo(str(err), err=True)
    sys.exit(err.exit_code)


def handles_errors(fn):
    """Turn a SymbioError into its message and exit code; no traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SymbioError as err:
            _fail(err)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
        except (click.exceptions.Exit, click.ClickException, SystemExit):
            raise
        except Exception as exc:  # a bug in symbio, not the user's mistake
            if os.environ.get("SYMBIO_DEBUG"):
                raise
            click.echo(
                f"internal error: {type(exc).__name__}: {exc}\n"
                "  (a bug in symbio; rerun with SYMBIO_DEBUG=1 for the traceback and report it)",
                err=True,
            )
            sys.exit(EXIT_INTERNAL)

    return wrapper


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` all at once: a reader sees the old file or the new one."""
    directory = os.path.dirname(os.path.abspath(path)) or "."
    try:
        fd, tmp = tempfile.mkstemp(prefix=".symbio-", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None
    try:
        os.fchmod(fd, _file_mode(path))  # mkstemp makes it 0600; give it what open() would
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _file_mode(path: str) -> int:
    """The existing file's permissions, or a new file's under the umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _emit_json(data) -> None:
    click.echo(json.dumps(data, indent=2, allow_nan=False, default=str))


def _console():
    from rich.console import Console

    return Console()


model_argument = click.argument("model", type=click.Path(exists=True, dir_okay=False))
instance_argument = click.argument("instance", required=False, type=click.Path(exists=True, dir_okay=False))


_COMPILE_OPTIONS = [
    click.option("--observations", type=click.Path(exists=True, dir_okay=False),
                 help="DDC: the observations of the real step (HYPE's list, key: value lines, or JSON)."),
    click.option("--reward", type=click.Choice(["first_match", "additive"]), default=None,
                 help="DDC: first matching reward clause (HYPE, default) or the sum of all matching ones."),
    click.option("--frame-axioms/--no-frame-axioms", default=True,
                 help="DDC: generate frame axioms (default), or HYPE's 'undefined' for every variable."),
    click.option("--grounder", type=click.Choice(["asp", "python"]), default="asp",
                 help="DDC: ground with clingo (default; Python where ASP cannot), or in Python only."),
    click.option("--persistence/--no-persistence", default=False,
                 help="RDDL: let a state fluent without a cpf keep its value (a generated frame axiom)."),
    click.option("--max-joint-actions", type=int, default=16384, show_default=True,  # = CompileOptions
                 help="RDDL: stop when more joint actions than this satisfy the preconditions."),
    click.option("--max-states", type=int, default=None, help="Stop enumerating beyond this many states."),
    click.option("-v", "--verbose", is_flag=True, help="List what the compiler skipped or grounded in Python."),
]


def compile_options(fn):
    """Add the compiler's options; the command receives them as ``copts``."""
    from .compiler import CompileOptions

    @functools.wraps(fn)
    def wrapper(*args, observations, reward, frame_axioms, grounder, persistence, max_joint_actions, verbose,
                **kwargs):
        copts = CompileOptions(
            observations=observations,
            reward_mode=reward,
            frame_axioms=frame_axioms,
            grounder=grounder,
            persistence=persistence,
            max_joint_actions=max_joint_actions,
            verbose=verbose,
        )
        return fn(*args, copts=copts, **kwargs)

    for opt in reversed(_COMPILE_OPTIONS):
        wrapper = opt(wrapper)
    return wrapper


def with_options(options):
    def deco(fn):
        for opt in reversed(options):
            fn = opt(fn)
        return fn

    return deco


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="symbio")
def cli():
    """Plan for robots that can ask for help: compile DDC/RDDL domains and solve them."""


def _notes(compiled, verbose):
    for warning in compiled.warnings:
        click.echo(f"warning: {warning}", err=True)
    if verbose:
        for note in compiled.notes:
            click.echo(f"note: {note}", err=True)


@cli.command("compile")
@model_argument
@instance_argument
@compile_options
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write the IR as JSON to this file.")
@click.option("--timings", is_flag=True, help="Print the time of each compiler phase.")
@click.option("--explain", is_flag=True, help="List the generated frame axioms and what they cover.")
@click.option("--check", is_flag=True, help="Validate only (the validator always runs; this skips enumeration).")
@handles_errors
def compile_cmd(model, instance, copts, max_states, as_json, output,
                timings, explain, check):
    """Compile MODEL (and an RDDL INSTANCE) to the grounded MDP; report its size."""
    from .compiler import compile_file
    from .compiler.explain import frame_axiom_report
    from .compiler.mdp.flatten import DEFAULT_MAX_STATES, build_flat
    from .compiler.ir.json_form import dumps
    from .errors import LimitError

    t0 = time.perf_counter()
    compiled = compile_file(model, instance, copts)
    _notes(compiled, copts.verbose)
    m = compiled.model
    flat = None
    limit_note = None
    if not check and max_states != 0:
        try:
            flat = build_flat(m, max_states or DEFAULT_MAX_STATES, compiled.timings)
        except LimitError as err:
            limit_note = err.message
    text = dumps(m) if output else None
    if output:
        write_atomic(output, text)
    elapsed = time.perf_counter() - t0
    axioms = frame_axiom_report(m, flat) if explain else None
    summary = {
        "language": compiled.language,
        "name": m.name,
        "state_vars": len(m.state_vars),
        "interm_vars": len(m.interm_vars),
        "actions": len(m.actions),
        "reachable_states": None if flat is None else flat.n_states,
        "frame_axioms": len(m.frame_axioms),
        "time_s": elapsed,
    }
    if timings:
        summary["timings"] = dict(compiled.timings)
    if axioms is not None:
        summary["explain"] = axioms
    if limit_note:
        summary["note"] = limit_note
    if as_json:
        _emit_json(summary)
        return
    console = _console()
    from rich.table import Table

    table = Table(title=f"{m.name} ({compiled.language})", show_header=False)
    for key in ("state_vars", "interm_vars", "actions", "reachable_states", "frame_axioms"):
        value = summary[key]
        table.add_row(key.replace("_", " "), "not enumerated" if value is None else str(value))
    table.add_row("time", f"{elapsed:.3f} s")
    console.print(table)
    if limit_note:
        console.print(f"[yellow]note:[/] {limit_note}")
    if output:
        console.print(f"wrote {output}")
    if timings:
        t = Table(title="phases")
        t.add_column("phase")
        t.add_column("seconds", justify="right")
        for name, secs in compiled.timings.items():
            t.add_row(name, f"{secs:.4f}")
        console.print(t)
    if axioms is not None:
        _print_axioms(console, axioms)


def _print_axioms(console, axioms):
    if not axioms:
        console.print("no generated frame axioms")
        return
    console.print(f"{len(axioms)} generated frame axiom(s):")
    for ax in axioms:
        covers = ax["covers_actions"]
        shown = ", ".join(covers[:8]) + (f", ... ({len(covers)} actions)" if len(covers) > 8 else "")
        line = f"  {ax['variable']} {ax['rule']}"
        if ax.get("applied") is not None:
            line += f"  [applied on {ax['applied']} reachable branches]"
        console.print(line, highlight=False)
        console.print(f"      actions: {shown or 'none'}", highlight=False)


def solve_options(fn):
    opts = [
        click.option("--backend", default="vi", show_default=True, help="Solver backend (vi, hype)."),
        click.option("--horizon", "--depth", "horizon", type=int, default=None,
                     help="Steps to plan ahead (HYPE's depth); default: the model's."),
        click.option("--discount", type=float, default=None, help="Discount factor; default: the model's."),
        click.option("--episodes", type=int, default=None, help="Monte Carlo backends: episodes per decision."),
        click.option("--seed", type=int, default=None, help="Random seed (a fixed seed reproduces a decision)."),
        click.option("--deadline", type=float, default=None, help="Anytime backends: return the best action after SEC seconds."),
    ]
    for opt in reversed(opts + hype_options):
        fn = opt(fn)
    return fn


# HYPE's own parameters (backends/hype_mc/params.py documents them and their defaults)
hype_options = [
    click.option("--eps-start", type=float, default=None, help="hype: exploration probability of the first episode."),
    click.option("--eps-end", type=float, default=None, help="hype: exploration probability of the last episode."),
    click.option("--previous-episodes", type=int, default=None, help="hype: samples per depth the estimate uses."),
    click.option("--decay", type=float, default=None, help="hype: weight decay per episode of age."),
    click.option("--first-step-ratio", type=float, default=None,
                 help="hype: episodes of a session's first decision, as a multiple of --episodes."),
    click.option("--storing", type=click.Choice(["max", "return", "bellman"]), default=None,
                 help="hype: how episode values are backed up (HYPE: max)."),
    click.option("--exec-action", type=click.Choice(["best", "most"]), default=None,
                 help="hype: the best root action, or the one most often best."),
    click.option("--unseen", type=click.Choice(["renormalise", "explore", "optimistic"]), default=None,
                 help="hype: how successor mass no sample reached is valued."),
    click.option("--hype-mode", "hype_mode", type=click.Choice(["auto", "flat", "factored"]), default=None,
                 help="hype: likelihoods from the flat tables, the factored model, or whichever fits."),
    click.option("--max-value", type=float, default=None, help="hype: the optimistic value bound (overrides maxV)."),
]


def _settings(horizon, discount, seed, episodes, deadline, **hype):
    from .backends import SolveSettings

    given = {"episodes": episodes, "deadline": deadline}
    given.update({("mode" if k == "hype_mode" else k): v for k, v in hype.items()})
    options = tuple((k, v) for k, v in given.items() if v is not None)
    return SolveSettings(horizon=horizon, discount=discount, seed=seed, options=options)


@cli.command("solve")
@model_argument
@instance_argument
@compile_options
@solve_options
@click.option("--json", "as_json", is_flag=True, help="Print the decision as JSON.")
@handles_errors
def solve_cmd(model, instance, copts, max_states, backend, horizon, discount,
              episodes, seed, deadline, as_json, **hype):
    """Choose the best action at MODEL's initial (observed) state."""
    from .backends import Problem, get_backend
    from .compiler import compile_file
    from .compiler.mdp.flatten import DEFAULT_MAX_STATES

    chosen = get_backend(backend)
    given = sorted(k for k, v in hype.items() if v is not None)
    if given and chosen.name != "hype":
        raise UsageError(f"--{given[0].replace('_', '-')} is an option of --backend hype")
    compiled = compile_file(model, instance, copts)
    _notes(compiled, copts.verbose)
    problem = Problem(compiled.model, max_states or DEFAULT_MAX_STATES)
    decision = chosen.solve(problem, _settings(horizon, discount, seed, episodes, deadline, **hype))
    if as_json:
        _emit_json(decision.to_json())
        return
    _print_decision(decision)


def _print_decision(decision):
    from rich.table import Table

    console = _console()
    table = Table(title=f"{decision.backend}: best action {decision.action}")
    table.add_column("action")
    table.add_column("Q", justify="right")
    extra_cols = [k for k in ("stderr", "samples") if isinstance(decision.extra.get(k), dict)]
    for k in extra_cols:
        table.add_column(k, justify="right")
    samples = decision.extra.get("samples") if "samples" in extra_cols else None
    # an action without samples has only its optimistic bound: listed after the estimates
    unseen = (lambda label: samples.get(label) == 0) if samples else (lambda label: False)  # noqa: E731
    for label, q in sorted(decision.q.items(), key=lambda kv: (unseen(kv[0]), -kv[1])):
        mark = "[bold]" if label == decision.action else ""
        row = [f"{mark}{label}", f"{q:.4f} (bound)" if unseen(label) else f"{q:.4f}"]
        for k in extra_cols:
            v = decision.extra[k].get(label)
            row.append("" if v is None else (f"{v:.4f}" if isinstance(v, float) else str(v)))
        table.add_row(*row)
    console.print(table, highlight=False)
    horizon = "infinite" if decision.horizon is None else decision.horizon
    states = "" if decision.states is None else f", {decision.states} states"
    console.print(
        f"value {decision.value:.4f}, horizon {horizon}, discount {decision.discount}{states}, {decision.time_s:.3f} s",
        highlight=False,
    )
    if decision.extra.get("deadline_hit"):
        console.print(f"the deadline stopped it after {decision.extra.get('episodes')} episode(s)", highlight=False)


@cli.command("compare")
@model_argument
@instance_argument
@compile_options
@click.option("--horizon", "--depth", "horizon", type=int, default=None, help="Steps to plan ahead; default: the model's.")
@click.option("--discount", type=float, default=None, help="Discount factor; default: the model's.")
@click.option("--episodes", type=int, default=None, help="HYPE episodes per decision.")
@click.option("--seeds", type=int, default=20, show_default=True, help="HYPE runs, with seeds 0..K-1.")
@click.option("--deadline", type=float, default=None, help="HYPE: stop each run after SEC seconds.")
@with_options(hype_options)
@click.option("--json", "as_json", is_flag=True, help="Print the comparison as JSON.")
@handles_errors
def compare_cmd(model, instance, copts, max_states, horizon, discount, episodes,
                seeds, deadline, as_json, **hype):
    """Solve MODEL exactly (vi) and with HYPE over several seeds; compare per action."""
    from .backends import Problem
    from .backends.hype_mc.compare import compare
    from .compiler import compile_file
    from .compiler.mdp.flatten import DEFAULT_MAX_STATES

    compiled = compile_file(model, instance, copts)
    _notes(compiled, copts.verbose)
    problem = Problem(compiled.model, max_states or DEFAULT_MAX_STATES)
    result = compare(problem, _settings(horizon, discount, None, episodes, deadline, **hype), seeds)
    if as_json:
        _emit_json(result.to_json())
        return
    from rich.table import Table

    table = Table(title=f"vi vs hype over {len(result.seeds)} seeds: agreement {result.agreement:.0%}")
    for col in ("action", "vi Q", "hype mean", "hype std", "hype chose"):
        table.add_column(col, justify="left" if col == "action" else "right")
    fmt = lambda v: "" if v is None or v != v else f"{v:.4f}"  # noqa: E731
    for a, q in sorted(result.vi_q.items(), key=lambda kv: -kv[1]):
        mark = "[bold]" if a == result.vi_action else ""
        table.add_row(f"{mark}{a}", fmt(q), fmt(result.hype_q_mean.get(a)), fmt(result.hype_q_std.get(a)),
                      str(result.hype_choices.get(a, 0)))
    console = _console()
    console.print(table, highlight=False)
    gap = "" if result.gap is None else f", vi gap {result.gap:.4f}"
    console.print(f"horizon {result.horizon}, discount {result.discount}{gap}; hype median "
                  f"{float(sorted(result.times)[len(result.times) // 2]):.3f} s per decision", highlight=False)


@cli.command("simulate")
@model_argument
@instance_argument
@compile_options
@click.option("--policy", type=click.Choice(["random", "vi"]), default="random", show_default=True,
              help="random: uniform over the applicable actions; vi: value iteration's finite-horizon policy.")
@click.option("--episodes", type=int, default=1000, show_default=True, help="Episodes to simulate.")
@click.option("--seed", type=int, default=None, help="Random seed (a fixed seed reproduces the run).")
@click.option("--horizon", "--depth", "horizon", type=int, default=None, help="Steps per episode; default: the model's.")
@click.option("--discount", type=float, default=None, help="Discount factor; default: the model's.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@handles_errors
def simulate_cmd(model, instance, copts, max_states, policy, episodes, seed, horizon, discount, as_json):
    """Simulate episodes of MODEL from its initial state; print the mean return and its standard error."""
    import numpy as np

    from .backends import Problem, SolveSettings, resolve_horizon_discount
    from .compiler.mdp.simulator import RandomPolicy, Simulator, vi_policy
    from .compiler import compile_file
    from .compiler.mdp.flatten import DEFAULT_MAX_STATES

    compiled = compile_file(model, instance, copts)
    _notes(compiled, copts.verbose)
    m = compiled.model
    horizon, discount = resolve_horizon_discount(m, SolveSettings(horizon=horizon, discount=discount))
    if horizon is None:
        raise UsageError("simulating needs a finite horizon: give --horizon H")
    simulator = Simulator(m)
    if policy == "vi":
        chosen = vi_policy(Problem(m, max_states or DEFAULT_MAX_STATES), horizon, discount)
    else:
        chosen = RandomPolicy(simulator.sampler)
    result = simulator.run(chosen, episodes, horizon, discount, np.random.default_rng(seed))
    data = result.to_json()
    if policy == "vi":
        data["vi_value"] = float(chosen.result.root_value)
    if as_json:
        _emit_json(data)
        return
    stderr = "n/a" if data["stderr"] is None else f"{data['stderr']:.4f}"
    line = (f"{policy} policy, {episodes} episodes of {horizon} steps (discount {discount}):"
            f" mean return {result.mean:.4f} ± {stderr} (standard error)")
    if policy == "vi":
        line += f"; value iteration's value {data['vi_value']:.4f}"
    click.echo(line)
    click.echo(f"{result.steps} steps in {result.time_s:.3f} s ({result.steps_per_second:,.0f} steps/s)")


def main(argv=None):
    """Console-script entry point."""
    cli.main(args=argv, prog_name="symbio")


if __name__ == "__main__":  # pragma: no cover
    main()
