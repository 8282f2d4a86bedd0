"""The compiler: domain text in, validated grounded MDP (:mod:`.ir`) out.

:func:`compile_file` picks the front end by the file's language (the
registry of :mod:`.frontends`: DDC ``.pl``, RDDL ``.rddl``, the IR's own
``.json``), runs its phases with that front end's options passed in
explicitly, and validates the result; every phase is timed for ``symbio
compile --timings``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from ..errors import Location, ModelError, SymbioError, UsageError
from ..options import build, specs
from ..options import validate as validate_options
from .ddc.options import DdcOptions
from .frontends import Compiled, FrontEnd, detect, registry
from .ir.validate import validate
from .mdp.check import check_evaluable
from .rddl.options import RddlOptions
from .mdp.pauses import collector_paused
from .timers import phase

__all__ = ["Compiled", "DdcOptions", "FrontEnd", "PATHS", "RddlOptions", "compile_file", "compile_for_sampling",
           "front_end_options", "validate_model"]

PATHS = ("auto", "ground", "lazy")


def front_end_options(front_end: FrontEnd, given) -> object:
    """``given`` as ``front_end``'s options: ``None`` (the defaults), an instance, or a mapping.

    A mapping holds field names and values; a name that belongs to another
    language's options is a usage error that says whose it is.
    """
    if given is None:
        return front_end.options()
    if isinstance(given, Mapping):
        own = {s.name for s in specs(front_end.options)}
        for name, value in given.items():
            if name in own or value is None:
                continue
            owners = [fe for fe in registry().values() if name in {s.name for s in specs(fe.options)}]
            if owners:
                flag = next(s.flag for s in specs(owners[0].options) if s.name == name)
                raise UsageError(f"{flag} is an option of {', '.join(o.name for o in owners)}"
                                 f" files; this is a {front_end.name} file")
        return build(front_end.options, {k: v for k, v in given.items() if k in own}, front_end.name)
    if isinstance(given, front_end.options):
        return validate_options(given, front_end.name)
    raise UsageError(f"{type(given).__name__} are not options of {front_end.name} files"
                     f" (they are {front_end.options.__name__})")


def validate_model(model):
    """Every check of a model: its structure (:mod:`.ir.validate`), then what evaluation shows (:mod:`.mdp.check`)."""
    return check_evaluable(validate(model))


def compile_file(path: str, instance: str | None = None, options=None) -> Compiled:
    """Compile one model file (and an instance file, where the language has them) to a validated model."""
    front_end = detect(path)
    if instance is not None and not front_end.takes_instance:
        raise UsageError(f"a {front_end.name} file takes no instance file (got {instance})")
    with collector_paused():
        compiled = front_end.compile(path, instance, front_end_options(front_end, options))
        timings = dict(compiled.timings)
        with phase(timings, "validate"):
            if compiled.language == "ir":
                _validate_ir_file(compiled.model, path)
            else:
                validate_model(compiled.model)
    return dataclasses.replace(compiled, timings=timings)


def compile_for_sampling(path: str, instance: str | None = None, options=None, choice: str = "auto") -> Compiled:
    """The model a sampling planner or the simulator runs on: grounded, or DDC's lazy model.

    ``choice`` is ``--path``: ``ground`` is :func:`compile_file`; ``lazy`` never
    grounds (DDC only); ``auto`` grounds unless the program has a continuous
    distribution, and goes lazy when grounding stops at its budget (a
    :class:`~symbio.errors.GroundingLimitError`: values that keep growing).
    The lazy model keeps why it was not grounded, for the message of a
    backend that needs a finite model.
    """
    from ..errors import GroundingLimitError

    if choice not in PATHS:
        raise UsageError(f"--path must be one of {', '.join(PATHS)} (got {choice!r})")
    front_end = detect(path)
    if front_end.name != "ddc":
        if choice == "lazy":
            raise UsageError(f"--path lazy plans on DDC domains without grounding them; this is a"
                             f" {front_end.name} file (use --path ground or auto)")
        return compile_file(path, instance, options)
    if choice == "ground":
        return compile_file(path, instance, options)
    from .ddc.lazy import compile_lazy, continuous_clause

    if instance is not None:
        raise UsageError(f"a {front_end.name} file takes no instance file (got {instance})")
    opts = front_end_options(front_end, options)
    if choice == "lazy":
        return compile_lazy(path, opts)
    rule = continuous_clause(path, opts)
    if rule is not None:
        reason = ModelError(f"the clause has the continuous distribution {rule.dist}", rule.loc)
        return compile_lazy(path, opts, reason)
    try:
        return compile_file(path, instance, options)
    except GroundingLimitError as err:
        return compile_lazy(path, opts, err)


def _validate_ir_file(model, path: str) -> None:
    """Validate a model read from an IR file: what it gets wrong is that file's mistake, located there.

    An error the checks raise is at ``path`` (the node's own clause, where it
    names one, follows in a note: the file was changed after that clause was
    compiled, or written by hand); a node of the
    wrong type (an object where an expression is, a number where an atom's
    name is) trips the checks written for models the compiler built, and is
    a malformed IR file at ``path`` too.
    """
    try:
        validate_model(model)
    except SymbioError as err:
        notes = tuple(err.notes)
        if err.location is not None and err.location.file != path:  # a node's clause: the file is still at fault
            notes = (f"the node was compiled from {err.location}",) + notes
        raise type(err)(err.message, Location(path), notes) from None
    except (TypeError, KeyError, IndexError, AttributeError, ValueError, OverflowError) as exc:
        raise ModelError(f"malformed IR file: {type(exc).__name__}: {exc}", Location(path)) from None
    except RecursionError:
        raise ModelError("an expression of the IR file nests too deeply to check", Location(path)) from None
