"""Grounding RDDL: objects, typed fluents and deterministic formulas to the IR.

:class:`Universe` holds what an instance fixes: the values of every type
(objects from the instance, enum literals from the domain), the pvariable
declarations, the non-fluent values and the ground state, action and
intermediate variables with their layers. :class:`Lowerer` grounds a
deterministic formula under variable bindings into an IR expression: ``?x``
becomes an object, non-fluents become constants, quantifiers and aggregations
expand over their types, and everything constant folds away as it is built
(:mod:`.fold`). Randomness is :mod:`.lift`'s business.

Values: ``bool`` for booleans, ``int`` and ``float`` for numbers, objects by
name (``c1``) and enum literals with their ``@`` (``@high``).
"""

from __future__ import annotations

import itertools
from contextlib import contextmanager
from dataclasses import dataclass

from ...errors import GroundingError, Location
from . import ast as A
from ..ir.expr import Const, Expr, Layer, Ref
from .read import token_location
from .fold import (
    BOOL,
    as_const_number,
    NUM,
    SYM,
    kind,
    mk_and,
    mk_arith,
    mk_call,
    mk_cmp,
    mk_equiv,
    mk_implies,
    mk_ite,
    mk_neg,
    mk_not,
    mk_or,
    mk_product,
    mk_sum,
    number,
)
from ..ir.values import Value, atom, format_value, is_numeric

PRIMITIVE = ("bool", "int", "real")


@dataclass(frozen=True, slots=True)
class GroundFluent:
    """One ground state, action or intermediate fluent."""

    name: str
    args: tuple[str, ...]
    decl: A.PVarDecl

    @property
    def atom(self) -> Value:
        return atom(self.name, *self.args)

    def __str__(self) -> str:
        return format_value(self.atom, "rddl")


def describe_fluent(name: str, args: tuple) -> str:
    return format_value(atom(name, *args), "rddl")


class Universe:
    """Types, objects, declarations, non-fluent values and ground variables of one instance."""

    def __init__(self, program: A.RDDLProgram):
        self.program = program
        self.domain = program.domain
        self.instance = program.instance
        self.path_location = program.domain.location
        self._types()
        self._declarations()
        self._non_fluent_values()
        self._variables()

    # --- types and objects ---------------------------------------------------------

    def _types(self):
        d, inst, nf = self.domain, self.instance, self.program.non_fluents
        self.types: dict[str, tuple[str, ...]] = {}
        self.enum_types: set[str] = set()
        declared_objects: dict[str, A.TypeDecl] = {}
        for t in d.types:
            if t.name in self.types or t.name in declared_objects:
                raise GroundingError(f"type {t.name} is declared twice", t.location)
            if t.enum_values is not None:
                self.types[t.name] = tuple(t.enum_values)
                self.enum_types.add(t.name)
            else:
                declared_objects[t.name] = t
        objects: dict[str, list[str]] = {}
        for source in ((nf.objects if nf else ()), inst.objects):
            for type_name, objs in source:
                if type_name not in declared_objects:
                    where = nf.location if nf and source is nf.objects else inst.location
                    if type_name in self.enum_types:
                        raise GroundingError(f"{type_name} is an enum type: its values are fixed by the domain", where)
                    raise GroundingError(f"objects of the undeclared type {type_name}", where)
                bucket = objects.setdefault(type_name, [])
                bucket.extend(o for o in objs if o not in bucket)
        for name in declared_objects:
            self.types[name] = tuple(objects.get(name, ()))
        self.type_of_value: dict[str, str] = {}
        for name, values in self.types.items():
            for v in values:
                other = self.type_of_value.setdefault(v, name)
                if other != name:
                    raise GroundingError(f"{v} is a value of both {other} and {name}", self.domain.location)

    def resolve_literal(self, name: str, location: Location | None) -> str:
        """An ``@literal`` or object name as a value."""
        if name in self.type_of_value:
            return name
        if name.startswith("@") and name[1:] in self.type_of_value:
            return name[1:]  # RDDL 2018 may write an object as @obj
        raise GroundingError(f"{name} is neither an enum literal nor an object of this instance", location)

    def values_of(self, type_name: str, location: Location | None = None) -> tuple:
        if type_name == "bool":
            return (False, True)
        try:
            return self.types[type_name]
        except KeyError:
            raise GroundingError(f"unknown type {type_name}", location) from None

    # --- declarations --------------------------------------------------------------

    def _declarations(self):
        self.decls: dict[str, A.PVarDecl] = {}
        for pv in self.domain.pvariables:
            if pv.name in self.decls:
                raise GroundingError(f"pvariable {pv.name} is declared twice", pv.location)
            for p in pv.params:
                if p not in self.types:
                    raise GroundingError(f"{pv.name} has a parameter of the unknown type {p}", pv.location)
            if pv.range not in PRIMITIVE and pv.range not in self.types:
                raise GroundingError(f"{pv.name} has values of the unknown type {pv.range}", pv.location)
            self.decls[pv.name] = pv
        self.cpfs: dict[str, A.CpfDecl] = {}
        for cpf in self.domain.cpfs:
            decl = self.decls.get(cpf.fluent)
            if decl is None:
                raise GroundingError(f"a cpf for the undeclared fluent {cpf.fluent}", cpf.location)
            wants_prime = decl.kind == "state-fluent"
            if cpf.primed != wants_prime:
                what = "next-state fluent" if wants_prime else decl.kind
                shown = cpf.fluent + ("'" if wants_prime else "")
                raise GroundingError(f"the cpf of the {what} {cpf.fluent} must be written {shown}", cpf.location)
            if decl.kind in ("non-fluent", "action-fluent"):
                raise GroundingError(f"{cpf.fluent} is a {decl.kind} and cannot have a cpf", cpf.location)
            if len(cpf.params) != len(decl.params):
                raise GroundingError(f"the cpf of {cpf.fluent} has {len(cpf.params)} parameters, its declaration"
                                     f" {len(decl.params)}", cpf.location)
            if cpf.fluent in self.cpfs:
                raise GroundingError(f"{cpf.fluent} has two cpfs", cpf.location)
            self.cpfs[cpf.fluent] = cpf

    def default_value(self, decl: A.PVarDecl) -> Value:
        """The declared default (pyRDDLGym's type default when none is given)."""
        if decl.default is None:
            if decl.range == "bool":
                return False
            if decl.range == "int":
                return 0
            if decl.range == "real":
                return 0.0
            values = self.types[decl.range]
            if not values:
                raise GroundingError(f"{decl.name} has values of the empty type {decl.range}", decl.location)
            return values[0]
        return self.coerce(decl.default, decl, decl.location)

    def coerce(self, value, decl: A.PVarDecl, location) -> Value:
        """``value`` (as a parser gives it) as a value of ``decl``'s range."""
        r = decl.range
        if r == "bool":
            if isinstance(value, bool):
                return value
            if is_numeric(value) and value in (0, 1):
                return bool(value)
        elif r == "int":
            if is_numeric(value) and float(value).is_integer():
                return int(value)
        elif r == "real":
            if is_numeric(value):
                return float(value)
            if value in ("pos-inf", "neg-inf"):
                return float("inf") if value == "pos-inf" else float("-inf")
        elif isinstance(value, str):
            v = self.resolve_literal(value, location)
            if self.type_of_value.get(v) == r:
                return v
        raise GroundingError(f"{format_value(value, 'rddl') if not isinstance(value, str) else value} is not a"
                             f" value of {decl.name}, whose values are {r}", location)

    def check_args(self, decl: A.PVarDecl, args: tuple, location) -> tuple:
        if len(args) != len(decl.params):
            raise GroundingError(f"{decl.name} takes {len(decl.params)} arguments, not {len(args)}", location)
        out = []
        for a, t in zip(args, decl.params):
            v = self.resolve_literal(a, location) if isinstance(a, str) else a
            if self.type_of_value.get(v) != t:
                raise GroundingError(f"{v} is not a {t}, the type of that argument of {decl.name}", location)
            out.append(v)
        return tuple(out)

    def groundings(self, decl: A.PVarDecl) -> list[tuple]:
        return list(itertools.product(*(self.types[p] for p in decl.params)))

    # --- non-fluents ------------------------------------------------------------------

    def _non_fluent_values(self):
        self.nf_values: dict[tuple, Value] = {}
        nf = self.program.non_fluents
        for init in (nf.values if nf else ()) + self.instance.nf_values:
            decl = self.decls.get(init.fluent)
            if decl is None or decl.kind != "non-fluent":
                what = "undeclared" if decl is None else decl.kind
                raise GroundingError(f"non-fluents give a value to {init.fluent}, which is {what}"
                                     if decl else f"non-fluents give a value to the undeclared {init.fluent}",
                                     init.location)
            args = self.check_args(decl, init.args, init.location)
            self.nf_values[(decl.name, args)] = self.coerce(init.value, decl, init.location)

    def non_fluent(self, decl: A.PVarDecl, args: tuple) -> Value:
        v = self.nf_values.get((decl.name, args))
        return self.default_value(decl) if v is None else v

    # --- ground variables ------------------------------------------------------------------

    def _variables(self):
        self.state: list[GroundFluent] = []
        self.action: list[GroundFluent] = []
        self.interm: list[GroundFluent] = []
        self.layer_of: dict[tuple, tuple[Layer, int]] = {}
        self.inline: set[str] = set()  # real-valued deterministic intermediates, inlined where read
        for decl in self.domain.pvariables:
            if decl.kind == "state-fluent":
                if decl.range == "real":
                    raise GroundingError(
                        f"state fluent {decl.name} is real-valued: a finite model needs bool, int or enum"
                        " state fluents", decl.location)
                target, layer = self.state, Layer.CUR
            elif decl.kind == "action-fluent":
                if decl.range == "real":
                    raise GroundingError(
                        f"action fluent {decl.name} is real-valued: a finite model needs bool, int or enum"
                        " action fluents", decl.location)
                target, layer = self.action, Layer.ACTION
            elif decl.kind in ("interm-fluent", "derived-fluent"):
                if decl.range == "real":
                    self.inline.add(decl.name)
                    continue
                target, layer = self.interm, Layer.INTERM
            else:
                continue  # non-fluents are constants; observ-fluents do not exist in an MDP
            for args in self.groundings(decl):
                self.layer_of[(decl.name, args)] = (layer, len(target))
                target.append(GroundFluent(decl.name, args, decl))

    def variables(self, layer: Layer) -> list[GroundFluent]:
        return {Layer.CUR: self.state, Layer.NEXT: self.state, Layer.INTERM: self.interm,
                Layer.ACTION: self.action}[layer]

    def ref_kind(self, ref: Ref) -> str:
        r = self.variables(ref.layer)[ref.index].decl.range
        if r == "bool":
            return BOOL
        if r in ("int", "real"):
            return NUM
        return SYM

    def kind(self, e: Expr) -> str:
        return kind(e, self.ref_kind)

    def enum_domain(self, ref: Ref) -> tuple | None:
        r = self.variables(ref.layer)[ref.index].decl.range
        return None if r in PRIMITIVE else self.types[r]


# --- lowering deterministic formulas -------------------------------------------------------

_RELATIONAL = {"==": "==", "~=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">="}
_FUNCTION_ARITY = {
    "exp": 1, "ln": 1, "sqrt": 1, "abs": 1, "sgn": 1, "floor": 1, "ceil": 1, "round": 1,
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "sinh": 1, "cosh": 1, "tanh": 1,
    "log": 2, "pow": 2, "mod": 2, "div": 2, "min": 2, "max": 2,
}


class Lowerer:
    """Grounds deterministic RDDL formulas to IR expressions under variable bindings.

    ``context`` names what is being grounded (``the cpf of running'``) for
    error messages, ``location`` where it is written; a phase sets both for
    the formulas it lowers with ``with lowerer.grounding(context, location):``.
    The lowerer caches inlined intermediates and aggregates, so one serves
    every phase of a compilation.
    """

    def __init__(self, universe: Universe):
        self.u = universe
        self.context = "a formula"
        self.location: Location | None = None
        self._inlined: dict[tuple, Expr] = {}
        self._inlining: set[tuple] = set()
        self._aggregates: dict[tuple, tuple] = {}
        self._fluents: dict[tuple, tuple] = {}

    @contextmanager
    def grounding(self, context: str, location: Location | None):
        """Lower, inside the block, what ``context`` names (written at ``location``), for error messages."""
        saved = self.context, self.location
        self.context, self.location = context, location
        try:
            yield self
        finally:
            self.context, self.location = saved

    def fail(self, message: str, token: str | None = None):
        """A GroundingError in the current cpf; at ``token``'s first use there, when given."""
        loc = self.location
        if token is not None and loc is not None:
            loc = token_location(loc, token)
        raise GroundingError(f"{message} (in {self.context})", loc)

    def kind(self, e: Expr) -> str:
        return self.u.kind(e)

    def bindings(self, params: tuple[tuple[str, str], ...], env: dict):
        """Every extension of ``env`` binding ``params`` to the values of their types."""
        names = [v for v, _ in params]
        domains = []
        for v, t in params:
            if t not in self.u.types:
                self.fail(f"{v} ranges over the unknown type {t}")
            domains.append(self.u.types[t])
        for combo in itertools.product(*domains):
            out = dict(env)
            out.update(zip(names, combo))
            yield out

    # --- the formula --------------------------------------------------------------------

    def lower(self, node: A.Node, env: dict) -> Expr:
        method = _DISPATCH.get(type(node))
        if method is None:
            self.fail(f"an expression symbio cannot ground ({type(node).__name__})")
        return method(self, node, env)

    def _num(self, node: A.Num, env):
        return number(node.value)

    def _bool(self, node: A.Bool, env):
        return Const(node.value)

    def _lit(self, node: A.Lit, env):
        return Const(self.u.resolve_literal(node.name, self.location))

    def _var(self, node: A.VarRef, env):
        try:
            return Const(env[node.name])
        except KeyError:
            self.fail(f"the variable {node.name} is not bound", node.name)

    def _unary(self, node: A.Unary, env):
        a = self.lower(node.arg, env)
        if node.op == "~":
            return mk_not(a)
        if node.op == "-":
            return mk_neg(a)
        return a

    def _binary(self, node: A.Binary, env):
        op = node.op
        if op in ("^", "&"):
            left = self.lower(node.left, env)
            if left == Const(False):
                return left
            return mk_and(left, self.lower(node.right, env))
        if op == "|":
            left = self.lower(node.left, env)
            if left == Const(True):
                return left
            return mk_or(left, self.lower(node.right, env))
        a = self.lower(node.left, env)
        if op == "*" and as_const_number(a) == 0:
            return number(0)  # 0 * x: x is not grounded (often a large sum behind a false non-fluent)
        return self.combine(op, a, self.lower(node.right, env))

    def combine(self, op: str, a: Expr, b: Expr) -> Expr:
        """``a op b`` for an RDDL binary operator on grounded operands."""
        if op in ("+", "-", "*", "/"):
            self._numeric(a, op)
            self._numeric(b, op)
            return mk_arith(op, a, b)
        if op in ("^", "&"):
            return mk_and(a, b)
        if op == "|":
            return mk_or(a, b)
        if op == "=>":
            return mk_implies(a, b)
        if op == "<=>":
            return mk_equiv(a, b)
        return self.compare(_RELATIONAL[op], a, b)

    def _numeric(self, e: Expr, op: str):
        if self.kind(e) == SYM:
            self.fail(f"an object or enum value is used as a number in {op}")

    def compare(self, op: str, a: Expr, b: Expr) -> Expr:
        ka, kb = self.kind(a), self.kind(b)
        if (ka == SYM) != (kb == SYM):
            self.fail(f"an object or enum value is compared with a number ({op})")
        if ka == SYM:
            if op not in ("==", "!="):
                # enum values are ordered by their declaration (as in pyRDDLGym)
                return self._ordered_enum_compare(op, a, b)
            for ref, other in ((a, b), (b, a)):
                if isinstance(ref, Ref) and isinstance(other, Const):
                    domain = self.u.enum_domain(ref)
                    if domain is not None and other.value not in domain:
                        return Const(op == "!=")
        for x, kx, c, x_left in ((a, ka, b, True), (b, kb, a, False)):
            if kx == BOOL:
                if isinstance(c, Const) and not isinstance(c.value, bool) and is_numeric(c.value):
                    # a boolean (a one-term sum folds to one) against a number: which of 0, 1 pass?
                    passes = [v for v in (0, 1)
                              if mk_cmp(op, *((number(v), c) if x_left else (c, number(v)))) == Const(True)]
                    if len(passes) == 2:
                        return Const(True)
                    if not passes:
                        return Const(False)
                    return x if passes == [1] else mk_not(x)
        try:
            return mk_cmp(op, a, b)
        except ValueError as exc:
            self.fail(str(exc))

    def _ordered_enum_compare(self, op, a, b):
        """``<`` and friends on enum values compare their declaration order (as pyRDDLGym does)."""

        def position(value):
            t = self.u.type_of_value.get(value)
            return t, number(self.u.types[t].index(value))

        if isinstance(a, Const) and isinstance(b, Const):
            (ta, pa), (tb, pb) = position(a.value), position(b.value)
            if ta != tb:
                self.fail(f"{a.value} and {b.value} are values of different types")
            return mk_cmp(op, pa, pb)
        for ref, other, ref_first in ((a, b, True), (b, a, False)):
            if isinstance(ref, Ref) and isinstance(other, Const) and self.u.enum_domain(ref) is not None:
                _, po = position(other.value)
                hits = []
                for v in self.u.enum_domain(ref):
                    _, pv = position(v)
                    if mk_cmp(op, *((pv, po) if ref_first else (po, pv))) == Const(True):
                        hits.append(v)
                return mk_or(*(mk_cmp("==", ref, Const(v)) for v in hits))
        self.fail(f"enum values can be ordered ({op}) only against a literal")

    def _aggregate(self, node: A.Aggregate, env):
        # the same quantifier grounds the same way wherever its free variables agree
        # (exists_{?x, ?y} [GOAL(?x, ?y) ^ robot-at(?x, ?y)] in every cell's cpf)
        return self._memoised(self._aggregates, node, env, self._aggregate_uncached)

    def _memoised(self, cache: dict, node: A.Node, env, lower):
        """``lower(node, env)``, once per values of the node's free variables (a lowering reads nothing else
        of env; an error is raised each time, never kept)."""
        key = (id(node), tuple(env.get(v) for v in _free_variables(node)))
        hit = cache.get(key)
        if hit is not None and hit[0] is node:
            return hit[1]
        out = lower(node, env)
        cache[key] = (node, out)
        return out

    def _aggregate_uncached(self, node: A.Aggregate, env):
        op = node.op
        if op in ("argmax", "argmin"):
            return self._argbest(node, env)
        if op in ("forall", "exists"):
            stop = Const(op == "exists")
            parts = []
            for sub in self.bindings(node.params, env):
                e = self.lower(node.body, sub)
                if e == stop:
                    return stop
                parts.append(e)
            return mk_and(*parts) if op == "forall" else mk_or(*parts)
        parts = [self.lower(node.body, sub) for sub in self.bindings(node.params, env)]
        for p in parts:
            self._numeric(p, op)
        if op == "sum":
            return mk_sum(parts)
        if op == "prod":
            return mk_product(parts)
        if op == "avg":
            if not parts:
                self.fail("avg over an empty type")
            return mk_arith("/", mk_sum(parts), number(len(parts)))
        if not parts:
            self.fail(f"{op} over an empty type")
        return mk_call(op, parts)

    def _argbest(self, node: A.Aggregate, env):
        """``argmax_{?x : t} body``: the first value of t where body is largest (numpy's argmax)."""
        if len(node.params) != 1:
            self.fail(f"{node.op} ranges over one variable")
        var, type_name = node.params[0]
        values = self.u.values_of(type_name, self.location)
        if not values:
            self.fail(f"{node.op} over the empty type {type_name}")
        parts = [self.lower(node.body, dict(env, **{var: v})) for v in values]
        for p in parts:
            self._numeric(p, node.op)
        if all(self.kind(p) == BOOL for p in parts):
            # the first true one; none true gives the first value, as argmax of zeros does
            tests = parts if node.op == "argmax" else [mk_not(p) for p in parts]
            result = Const(values[0])
        else:
            best = mk_call("max" if node.op == "argmax" else "min", parts)
            tests = [mk_cmp("==", p, best) for p in parts]
            result = Const(values[-1])
        for value, test in reversed(list(zip(values, tests))):
            result = mk_ite(test, Const(value), result, self.kind)
        return result

    def _call(self, node: A.Call, env):
        name = node.name
        arity = _FUNCTION_ARITY.get(name)
        if arity is None:
            self.fail(f"the function {name}[...] is not supported", name)
        return self.call(name, [self.lower(a, env) for a in node.args])

    def call(self, name: str, args: list[Expr]) -> Expr:
        arity = _FUNCTION_ARITY.get(name)
        if arity is None:
            self.fail(f"the function {name}[...] is not supported")
        if len(args) != arity:
            self.fail(f"{name}[...] takes {arity} argument{'s' if arity > 1 else ''}, not {len(args)}")
        for a in args:
            self._numeric(a, name)
        return mk_call(name, args)

    def _if(self, node: A.If, env):
        c = self.lower(node.cond, env)
        if isinstance(c, Const):
            return self.lower(node.then if c.value else node.else_, env)
        return mk_ite(c, self.lower(node.then, env), self.lower(node.else_, env), self.kind)

    def switch_tests(self, node: A.Switch, env) -> list[tuple[Expr, A.Node]]:
        """(condition, branch) pairs of a switch, in order; the last condition is true."""
        subject = self.lower(node.subject, env)
        out, default = [], None
        covered = []
        for case in node.cases:
            if case.value is None:
                default = case.expr
                continue
            value = self.lower(case.value, env)
            covered.append(value)
            out.append((self.compare("==", subject, value), case.expr))
        if default is None:
            domain = self.u.enum_domain(subject) if isinstance(subject, Ref) else None
            values = {c.value for c in covered if isinstance(c, Const)}
            if isinstance(subject, Const):
                if subject.value not in values:
                    self.fail(f"switch has no case for {format_value(subject.value, 'rddl')} and no default")
            elif domain is None or not set(domain) <= values:
                self.fail("switch without a default must have a case for every value")
            if out:
                out[-1] = (Const(True), out[-1][1])
        else:
            out.append((Const(True), default))
        pruned = []
        for cond, branch in out:
            if cond == Const(False):
                continue
            pruned.append((cond, branch))
            if cond == Const(True):
                break
        return pruned

    def _switch(self, node: A.Switch, env):
        tests = self.switch_tests(node, env)
        result = self.lower(tests[-1][1], env)
        for cond, branch in reversed(tests[:-1]):
            result = mk_ite(cond, self.lower(branch, env), result, self.kind)
        return result

    def _random(self, node, env):
        self.fail("a random expression where a deterministic value is needed")

    def _unsupported(self, node: A.Unsupported, env):
        self.fail(f"{node.what} cannot be grounded")

    # --- fluents ---------------------------------------------------------------------------

    def _fluent(self, node: A.Fluent, env):
        # a fluent grounds the same wherever its variables agree (NORTH(?y, ?y2) in every cell's cpf of
        # Navigation: 10x fewer lowerings than bindings)
        return self._memoised(self._fluents, node, env, self._fluent_uncached)

    def _fluent_uncached(self, node: A.Fluent, env):
        u = self.u
        decl = u.decls.get(node.name)
        if decl is None:
            if not node.args and not node.primed and node.name in u.type_of_value:
                return Const(node.name)  # an object constant written bare
            self.fail(f"{node.name} is not a declared pvariable", node.name)
        args = [self._argument(a, env) for a in node.args]
        if len(args) != len(decl.params):
            self.fail(f"{decl.name} takes {len(decl.params)} argument{'s' if len(decl.params) != 1 else ''},"
                      f" not {len(args)}", decl.name)
        open_at = next((i for i, a in enumerate(args) if not isinstance(a, Const)), None)
        if open_at is not None:
            return self._expand_argument(node, decl, args, open_at)
        values = []
        for a, t in zip(args, decl.params):
            v = a.value
            if u.type_of_value.get(v) != t:
                self.fail(f"{format_value(v, 'rddl')} is not a {t}, the type of that argument of {decl.name}",
                          decl.name)
            values.append(v)
        return self.ground_fluent(decl, tuple(values), node.primed)

    def _argument(self, a: A.Node, env) -> Expr:
        if isinstance(a, A.VarRef):
            return self._var(a, env)
        if isinstance(a, A.Lit):
            return self._lit(a, env)
        if isinstance(a, A.Fluent) and not a.args and a.name not in self.u.decls:
            if a.name in self.u.type_of_value:
                return Const(a.name)
            self.fail(f"{a.name} is neither an object nor a pvariable", a.name)
        return self.lower(a, env)

    def _expand_argument(self, node, decl, args, i):
        """``f(g(?x))`` where ``g`` depends on the state: a case split over g's values."""
        arg = args[i]
        if not isinstance(arg, Ref) or self.u.enum_domain(arg) is None:
            self.fail(f"an argument of {decl.name} must be an object, a variable or an object-valued fluent")
        result = None
        for value in reversed(self.u.enum_domain(arg)):
            fixed = list(args)
            fixed[i] = Const(value)
            rest = next((j for j, a in enumerate(fixed) if not isinstance(a, Const)), None)
            if rest is not None:
                branch = self._expand_argument(node, decl, fixed, rest)
            else:
                branch = self.ground_fluent(decl, tuple(a.value for a in fixed), node.primed)
            result = branch if result is None else mk_ite(mk_cmp("==", arg, Const(value)), branch, result, self.kind)
        return result

    def ground_fluent(self, decl: A.PVarDecl, args: tuple, primed: bool) -> Expr:
        u = self.u
        if primed and decl.kind != "state-fluent":
            self.fail(f"{decl.name}' is primed but {decl.name} is a {decl.kind}")
        if decl.kind == "non-fluent":
            v = u.non_fluent(decl, args)
            return number(v) if is_numeric(v) and not isinstance(v, bool) else Const(v)
        if decl.kind == "observ-fluent":
            self.fail(f"{decl.name} is an observ-fluent: an MDP has no observations to read")
        if decl.name in u.inline:
            return self._inline(decl, args)
        layer, index = u.layer_of[(decl.name, args)]
        if primed:
            layer = Layer.NEXT
        return Ref(layer, index)

    def _inline(self, decl: A.PVarDecl, args: tuple) -> Expr:
        """A real-valued deterministic intermediate: its formula where it is read."""
        key = (decl.name, args)
        if key in self._inlined:
            return self._inlined[key]
        cpf = self.u.cpfs.get(decl.name)
        if cpf is None:
            self.fail(f"{decl.name} has no cpf")
        if key in self._inlining:
            self.fail(f"{decl.name} depends on itself")
        with self.grounding(f"the cpf of {describe_fluent(decl.name, args)}", cpf.location):
            self._inlining.add(key)
            try:
                if _has_random(cpf.expr):
                    self.fail(f"{decl.name} is a real-valued intermediate fluent with a random value: it cannot be"
                              " grounded to a finite model")
                e = self.lower(cpf.expr, dict(zip(cpf.params, args)))
            finally:
                self._inlining.discard(key)
        self._inlined[key] = e
        return e


_FREE_CACHE: dict[int, tuple[A.Node, tuple[str, ...]]] = {}


def _free_variables(node) -> tuple[str, ...]:
    """The ``?x`` variables ``node`` reads that it does not bind itself, sorted."""
    hit = _FREE_CACHE.get(id(node))
    if hit is not None and hit[0] is node:
        return hit[1]
    found: set[str] = set()

    def visit(n, bound):
        if isinstance(n, A.VarRef):
            if n.name not in bound:
                found.add(n.name)
        elif isinstance(n, A.Aggregate):
            visit(n.body, bound | {v for v, _ in n.params})
        elif isinstance(n, A.Unary):
            visit(n.arg, bound)
        elif isinstance(n, A.Binary):
            visit(n.left, bound)
            visit(n.right, bound)
        elif isinstance(n, (A.Call, A.Dist)):
            for a in n.args:
                visit(a, bound)
        elif isinstance(n, A.Fluent):
            for a in n.args:
                visit(a, bound)
        elif isinstance(n, A.If):
            for a in (n.cond, n.then, n.else_):
                visit(a, bound)
        elif isinstance(n, A.Switch):
            visit(n.subject, bound)
            for c in n.cases:
                if c.value is not None:
                    visit(c.value, bound)
                visit(c.expr, bound)
        elif isinstance(n, A.Discrete):
            for value, prob in n.cases:
                visit(value, bound)
                visit(prob, bound)

    visit(node, frozenset())
    out = tuple(sorted(found))
    _FREE_CACHE[id(node)] = (node, out)
    return out


_RANDOM_CACHE: dict[int, tuple[A.Node, bool]] = {}


def _has_random(node) -> bool:
    hit = _RANDOM_CACHE.get(id(node))
    if hit is not None and hit[0] is node:
        return hit[1]
    if isinstance(node, (A.Dist, A.Discrete)):
        out = True
    elif isinstance(node, A.Unary):
        out = _has_random(node.arg)
    elif isinstance(node, A.Binary):
        out = _has_random(node.left) or _has_random(node.right)
    elif isinstance(node, A.Aggregate):
        out = _has_random(node.body)
    elif isinstance(node, A.Call):
        out = any(_has_random(a) for a in node.args)
    elif isinstance(node, A.If):
        out = _has_random(node.cond) or _has_random(node.then) or _has_random(node.else_)
    elif isinstance(node, A.Switch):
        out = _has_random(node.subject) or any(_has_random(c.expr) for c in node.cases)
    elif isinstance(node, A.Fluent):
        out = any(_has_random(a) for a in node.args)
    else:
        out = False
    _RANDOM_CACHE[id(node)] = (node, out)
    return out


has_random = _has_random

_DISPATCH = {
    A.Num: Lowerer._num,
    A.Bool: Lowerer._bool,
    A.Lit: Lowerer._lit,
    A.VarRef: Lowerer._var,
    A.Fluent: Lowerer._fluent,
    A.Unary: Lowerer._unary,
    A.Binary: Lowerer._binary,
    A.Aggregate: Lowerer._aggregate,
    A.Call: Lowerer._call,
    A.If: Lowerer._if,
    A.Switch: Lowerer._switch,
    A.Dist: Lowerer._random,
    A.Discrete: Lowerer._random,
    A.Unsupported: Lowerer._unsupported,
}
