"""A model as flat tables for the generic evaluator (:mod:`.vm`): the cheap per-model step.

Where :mod:`.codegen` writes a model's decision lists as source text (which
numba then compiles, seconds to minutes per model), this module writes them
as two flat arrays that one evaluator, compiled once per machine, runs:

* ``I`` (int64): a header (:data:`H_NS` ...), the expressions' postfix
  bytecode (four ints per instruction: opcode, three operands; jumps hold
  absolute positions), each expression's (start, end), the decision list of
  every variable (rules, outcomes, the default), the preconditions, the
  rewards and the terminal test;
* ``F`` (float64): constants and each variable's value codes.

Every value lives in one float stack: a truth value as 0/1, a number as
itself (NaN undefined), a term as its global symbol id (-1 undefined), as
:class:`~..evaluate.Tables` codes them. A row being evaluated is one int
vector of value indices: the current state, the intermediates, the next
state, the action's values and its index (``vals``; :func:`addr`).

The translation follows :class:`.codegen.Emitter` case by case (undefined
values, a term against a number, the domain checks, the probability checks,
first-match and additive rewards), and raises :class:`.codegen.Unsupported`
where the emitter does: the caller keeps the interpreter, which reports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...ir.expr import TRUE, And, Arith, Call, Cmp, Const, Defined, Expr, Ite, Layer, Neg, Not, Or, Ref, refs
from ...ir.model import CPD, UNDEF, Categorical, DefaultKind, Model, Outcome, Reward, RewardMode, Rule
from ...ir.values import is_numeric
from ..evaluate import BOOL, NUM, SYM, Tables
from ..program import specialize_reward
from ..simplify import specialize
from .codegen import Unsupported, constant_index

# opcodes (the evaluator tests the first ones first: keep the frequent ones low). The ``K`` forms take a
# constant operand (F[a]) in place of a pushed one; ADDB adds a truth-valued variable; LOADP pushes the
# probability the rule's earlier outcome a computed (a subexpression equal to it: ``1 - p``)
(OP_BOOLREF, OP_EQK, OP_CONST, OP_ADDB, OP_ADDK, OP_MULK, OP_CODEREF, OP_JF_KEEP, OP_JT_KEEP, OP_ADD, OP_MUL,
 OP_DIVK, OP_LOADP, OP_NEK, OP_NOT, OP_SUB, OP_SUBK, OP_RSUBK, OP_LTK, OP_LEK, OP_GTK, OP_GEK, OP_EQF, OP_NENK,
 OP_LT, OP_LE, OP_GT, OP_GE, OP_EQ, OP_NEN, OP_NE, OP_JF, OP_JMP, OP_TRUTH, OP_DEFINED, OP_SYMEQ, OP_SYMNE,
 OP_DEFK, OP_AND2, OP_DIV, OP_RDIVK, OP_NEG, OP_CALL1, OP_MIN, OP_MAX, OP_POW, OP_MOD, OP_FDIV, OP_LOGB,
 OP_VARN, OP_JFV, OP_JFNV, OP_JTV, OP_JTNV, OP_SUMB, OP_OR2, OP_SELECT) = range(57)
# the column form's and/or of the value below and a variable test (addr, k): x and (v == k), x and (v != k),
# x or (v == k), x or (v != k), in place (the test's column is never pushed)
OP_ANDV, OP_ANDNV, OP_ORV, OP_ORNV = range(57, 61)
# VARN: a variable has not the value (not (x == k)); JFV/JFNV/JTV/JTNV (target, addr, k): an operand of
# and/or that tests a variable, fused with its jump; SUMB (table, n): a sum of truth-valued variables.
# The column form (``columns``: one instruction over many rows, :func:`.vm.vstep_rows`) has no jumps: and/or
# evaluate every operand (AND2, OR2), if-then-else both branches (SELECT: cond, then, else)

UNARY_CODES = {name: i for i, name in enumerate((
    "exp", "ln", "sqrt", "abs", "sgn", "floor", "ceil", "round", "sin", "cos", "tan", "asin", "acos", "atan",
    "sinh", "cosh", "tanh"))}
BINARY_OPS = {"pow": OP_POW, "mod": OP_MOD, "div": OP_FDIV, "log": OP_LOGB}
ARITH_OPS = {"+": OP_ADD, "-": OP_SUB, "*": OP_MUL, "/": OP_DIV}
CMP_OPS = {"<": OP_LT, "<=": OP_LE, ">": OP_GT, ">=": OP_GE, "==": OP_EQ, "!=": OP_NE}
ARITH_K = {"+": OP_ADDK, "-": OP_SUBK, "*": OP_MULK, "/": OP_DIVK}
ARITH_RK = {"+": OP_ADDK, "-": OP_RSUBK, "*": OP_MULK, "/": OP_RDIVK}  # constant on the left: K op x
CMP_K = {"<": OP_LTK, "<=": OP_LEK, ">": OP_GTK, ">=": OP_GEK, "==": OP_EQF, "!=": OP_NENK}
KIND_CODES = {BOOL: 0, NUM: 1, SYM: 2}

# the header of I
(H_NS, H_NI, H_NA, H_NACT, H_K, H_STACK, H_EXPRS, H_CPDS, H_PRE, H_TERM, H_REW, H_TREW, H_NVALS,
 H_ASSIGN, H_SPEC) = range(15)  # H_ASSIGN: where the actions' value rows start (the single-state entry appends them)
# H_SPEC: ``translate(per_action=True)``'s tables only (else 0): where each action's reward offset sits in I,
# so that a step under a known action reads that action's own decision lists and reward
HEADER = 16

# a rule: condition, kind, outcome count, outcome offset, the condition's test (:meth:`_Writer.test`); an
# outcome of a constant rule: value index, F index of its probability; of a computed rule: value mode and two
# arguments, its value expression, its probability expression. A reward term: condition, value, the
# condition's test, the value's shortcut (1, F index: a constant)
RULE_WIDTH, CONST_WIDTH, OUT_WIDTH, CPD_WIDTH, TERM_WIDTH, PRE_WIDTH = 7, 2, 5, 5, 7, 4
TEST_EVAL, TEST_VAR, TEST_CONST, TEST_NVAR = 0, 1, 2, 3
# the enumeration's lists only (``translate(per_action=True)``; any other reader may evaluate the condition
# instead): a conjunction of variable tests, (TEST_CONJ, table, n): n entries (addr << 32) | (index << 1) |
# negated in I (:func:`conj_row`)
TEST_CONJ = 4
MAX_CONJ = 16
RULE_CONST, RULE_COMPUTED = 0, 1
VAL_CONST, VAL_SYM, VAL_BOOL, VAL_NUM = 0, 1, 2, 3
# VAL_NUM whose value is one variable's, or that and constants (x + 1): its table also holds, after the
# sorted values' order, the variable's address and the target index of each of its value indices
# (:func:`_value_map`); an engine may read that instead of computing and searching
VAL_NUMMAP = 4
DEF_PERSIST, DEF_UNDEF, DEF_VALUE, DEF_ERROR = 0, 1, 2, 3
_DEFAULTS = {DefaultKind.PERSIST: DEF_PERSIST, DefaultKind.UNDEF: DEF_UNDEF, DefaultKind.VALUE: DEF_VALUE,
             DefaultKind.ERROR: DEF_ERROR}
MODE_ADDITIVE, MODE_FIRST = 0, 1


@dataclass(frozen=True)
class Program:
    """The tables of one model and the facts the entries need."""

    I: np.ndarray
    F: np.ndarray
    n_interm: int
    n_next: int
    n_vals: int
    max_outcomes: int
    stack: int
    branch_reward: tuple[bool, ...]
    # ``translate(per_action=True)`` (the flat builder's enumeration): the decision list of variable ``pos``
    # under action ``a`` is also header row ``(a + 1) * (n_interm + n_next) + pos`` (after the model's own
    # lists, which every other entry reads), the rules an action test rules out dropped. Per action, which branch values each variable reads, as one int64 table: NV flags (1:
    # it reads its own or a later position, evaluated on every branch prefix), then NV + 1 offsets into
    # the rest, then per position the later positions that read it (whose outcomes are stale when its
    # value changes; the others are computed once per state). Per action, its reward's offset in I
    branch_dep: tuple[np.ndarray, ...] | None = None
    reward_at: np.ndarray | None = None


def addr(layer: Layer, index: int, ns: int, ni: int) -> int:
    """Position of a variable in a row's ``vals``: cur, interm, next, action values (and index)."""
    if layer is Layer.CUR:
        return index
    if layer is Layer.INTERM:
        return ns + index
    if layer is Layer.NEXT:
        return ns + ni + index
    return 2 * ns + ni + index


class _Writer:
    """Expressions to bytecode, each once (by identity: a model's nodes are shared)."""

    def __init__(self, tables: Tables, ns: int, ni: int, columns: bool = False):
        self.columns = columns
        self.depth = 1  # the column form: the deepest stack of an expression
        self.tables = tables
        self.ns, self.ni = ns, ni
        self.sym_tables: dict[int, int] = {}  # a variable table's id -> the offset of its symbol-to-index table
        self.code: list[int] = []
        self.F: list[float] = []
        self.I_extra: list[int] = []  # lookup tables (symbol -> index, number order), placed after the code
        self.exprs: list[tuple[int, int]] = []
        self._memo: dict[tuple[int, str], tuple[int, str]] = {}
        self._keep: list[Expr] = []
        self._codes: dict[tuple[int, int], int] = {}
        self._floats: dict[float, int] = {}
        self.longest = 1
        self.subst: dict[int, int] = {}  # node id -> earlier outcome whose probability it equals (LOADP)
        self.sums: list[int] = []  # code positions of SUMB instructions (their table offset is relative)

    # --- pools -------------------------------------------------------------------

    def const(self, f: float) -> int:
        if math.isnan(f):
            self.F.append(f)
            return len(self.F) - 1
        hit = self._floats.get(f)
        if hit is None or math.copysign(1.0, f) != math.copysign(1.0, self.F[hit]):
            hit = self._floats[f] = len(self.F)
            self.F.append(f)
        return hit

    def codes(self, layer: Layer, index: int) -> int:
        key = (0 if layer in (Layer.CUR, Layer.NEXT) else int(layer), index)
        hit = self._codes.get(key)
        if hit is None:
            t = self.tables.layer(layer)[index]
            hit = self._codes[key] = len(self.F)
            self.F.extend(float(x) for x in t.codes)
        return hit

    def extra(self, values) -> int:
        """Offset (relative to the extra section) of an int table."""
        off = len(self.I_extra)
        self.I_extra.extend(int(x) for x in values)
        return off

    def index_table(self, values) -> int:
        """An int table in the extra section whose offset, made absolute, a list header holds (never 0)."""
        return self.extra(values) + 1  # (+ 1: the header's 0 means no index; undone with the fix-up)

    # --- instructions ------------------------------------------------------------

    def pos(self) -> int:
        """Absolute position in I of the next instruction."""
        return HEADER + len(self.code)

    def ins(self, op: int, a: int = 0, b: int = 0, c: int = 0) -> int:
        p = len(self.code)
        self.code += [op, a, b, c]
        return p

    def truncate(self, n: int) -> None:
        """Drop the instructions from code index n on."""
        del self.code[n:]
        self.sums = [q for q in self.sums if q < n]

    def patch(self, p: int, target: int) -> None:
        self.code[p + 1] = target

    def addr(self, ref: Ref) -> int:
        return addr(ref.layer, ref.index, self.ns, self.ni)

    # --- expressions -------------------------------------------------------------

    def expression(self, e: Expr, want: str, earlier: tuple = ()) -> int:
        """The id of ``e`` compiled as a truth value (``bool``), a number (``num``) or as it is (``any``).

        ``earlier``: the probabilities of the rule's outcomes before this one; a
        subexpression equal to one of them reads the value computed for it.
        """
        subst = _shared(e, earlier) if earlier else {}
        key = (id(e), want, tuple((i, id(earlier[i])) for i in sorted(set(subst.values()))))
        hit = self._memo.get(key)
        if hit is not None:
            return hit[0]
        start = self.pos()
        self.subst = subst
        try:
            kind = self.emit(e)
        finally:
            self.subst = {}
        if want == "bool":
            self.to_bool(kind)
        elif want == "num":
            self.to_num(kind)
        end = self.pos()
        self.longest = max(self.longest, (end - start) // 4 + 1)
        if self.columns:
            self.depth = max(self.depth, _depth(self.code[start - HEADER:end - HEADER]))
        eid = len(self.exprs)
        self.exprs.append((start, end))
        self._memo[key] = (eid, kind)
        self._keep.append(e)
        return eid

    def instructions(self, eid: int) -> list[list[int]]:
        start, end = self.exprs[eid]
        return [self.code[p - HEADER:p - HEADER + 4] for p in range(start, end, 4)]

    def test(self, eid: int) -> list[int]:
        """How a condition is tested without the stack machine: (TEST_VAR, addr, index): a variable has a
        value; (TEST_CONST, truth, 0); else (TEST_EVAL, 0, 0)."""
        code = self.instructions(eid)
        if len(code) == 1:
            op, a, b, _ = code[0]
            if op in (OP_BOOLREF, OP_EQK):
                return [TEST_VAR, a, b]
            if op == OP_VARN:
                return [TEST_NVAR, a, b]
            if op == OP_CONST:
                return [TEST_CONST, int(self.F[a] != 0.0), 0]
        return [TEST_EVAL, 0, 0]

    def shortcut(self, eid: int) -> list[int]:
        """(1, F index) for a constant number, else (0, 0)."""
        code = self.instructions(eid)
        if len(code) == 1 and code[0][0] == OP_CONST:
            return [1, code[0][1]]
        return [0, 0]

    def kind_of(self, e: Expr) -> str:
        """The kind of an expression compiled with ``any``."""
        return self._memo[(id(e), "any", ())][1]

    def to_bool(self, kind: str) -> None:
        if kind == NUM:
            self.ins(OP_TRUTH)
        elif kind != BOOL:
            raise Unsupported("a term is used where a truth value is needed")

    def to_num(self, kind: str) -> None:
        if kind == SYM:
            raise Unsupported("a term is used where a number is needed")
        # a truth value is 0/1 already

    def bool(self, e: Expr) -> None:
        self.to_bool(self.emit(e))

    def num(self, e: Expr) -> None:
        self.to_num(self.emit(e))

    def var_test(self, e: Expr):
        """(addr, index, negated) when ``e`` only tests a variable's value (x, x == k, not ...), else None."""
        if self.subst and id(e) in self.subst:
            return None
        neg = False
        if isinstance(e, Not):
            if self.subst and id(e.arg) in self.subst:
                return None
            neg, e = True, e.arg
        if isinstance(e, Ref):
            t = self.tables.layer(e.layer)[e.index]
            return (self.addr(e), t.true_index, neg) if t.kind == BOOL else None
        if isinstance(e, Cmp) and e.op == "==" and isinstance(e.left, Ref) and isinstance(e.right, Const):
            return self.addr(e.left), self._const_index(e.left, e.right.value), neg
        return None

    def _const_index(self, ref: Ref, v) -> int:
        return constant_index(self.tables.layer(ref.layer)[ref.index], v)

    def emit(self, e: Expr) -> str:
        if self.subst:
            i = self.subst.get(id(e))
            if i is not None:
                self.ins(OP_LOADP, i)
                return NUM
        if isinstance(e, Const):
            v = e.value
            if v is UNDEF:
                self.ins(OP_CONST, self.const(-1.0))
                return SYM
            if isinstance(v, bool):
                self.ins(OP_CONST, self.const(1.0 if v else 0.0))
                return BOOL
            if is_numeric(v):
                self.ins(OP_CONST, self.const(float(v)))
                return NUM
            self.ins(OP_CONST, self.const(float(self.tables.symbol(v))))
            return SYM
        if isinstance(e, Ref):
            t = self.tables.layer(e.layer)[e.index]
            if t.kind == BOOL:
                self.ins(OP_BOOLREF, self.addr(e), t.true_index)
                return BOOL
            self.ins(OP_CODEREF, self.addr(e), self.codes(e.layer, e.index))
            return t.kind
        if isinstance(e, Defined):
            t = self.tables.layer(e.ref.layer)[e.ref.index]
            self.ins(OP_DEFINED, self.addr(e.ref), t.size)
            return BOOL
        if isinstance(e, Not):
            vt = self.var_test(e)
            if vt is not None:
                self.ins(OP_VARN, vt[0], vt[1])
                return BOOL
            self.bool(e.arg)
            self.ins(OP_NOT)
            return BOOL
        if isinstance(e, (And, Or)) and self.columns:
            is_and = isinstance(e, And)
            self.bool(e.args[0])
            for a in e.args[1:]:
                vt = self.var_test(a)
                if vt is not None:  # what self.bool(a) pushes (BOOLREF, EQK: v == k; VARN: v != k), fused
                    self.ins((OP_ANDNV if vt[2] else OP_ANDV) if is_and else (OP_ORNV if vt[2] else OP_ORV),
                             vt[0], vt[1])
                    continue
                self.bool(a)
                self.ins(OP_AND2 if is_and else OP_OR2)
            return BOOL
        if isinstance(e, (And, Or)):
            is_and = isinstance(e, And)
            jump = OP_JF_KEEP if is_and else OP_JT_KEEP
            holes = []
            for a in e.args[:-1]:
                vt = self.var_test(a)
                if vt is None:
                    self.bool(a)
                    holes.append(self.ins(jump))
                else:  # test and jump in one: push the decided value only when jumping
                    fused = (OP_JFNV if vt[2] else OP_JFV) if is_and else (OP_JTNV if vt[2] else OP_JTV)
                    holes.append(self.ins(fused, 0, vt[0], vt[1]))
            self.bool(e.args[-1])
            for h in holes:
                self.patch(h, self.pos())
            return BOOL
        if isinstance(e, Cmp):
            self._cmp(e)
            return BOOL
        if isinstance(e, Arith):
            op = ARITH_OPS.get(e.op)
            if op is None:
                raise Unsupported(f"unknown operator {e.op}")
            args = e.args
            k0 = _number(args[0])
            if k0 is not None and len(args) > 1 and _number(args[1]) is None:
                self.num(args[1])  # K op x: the same float as computed left to right
                self.ins(ARITH_RK[e.op], self.const(k0))
                rest = args[2:]
            else:
                run = 0
                if op == OP_ADD:
                    while run < len(args) and self._bool_ref(args[run]):
                        run += 1
                if run >= 2:  # a count of truth-valued variables, summed in order
                    pairs = []
                    for a in args[:run]:
                        pairs += [self.addr(a), self.tables.layer(a.layer)[a.index].true_index]
                    self.sums.append(self.ins(OP_SUMB, self.extra(pairs), run))
                    rest = args[run:]
                else:
                    self.num(args[0])
                    rest = args[1:]
            for a in rest:
                k = _number(a)
                if k is not None:
                    self.ins(ARITH_K[e.op], self.const(k))
                elif op == OP_ADD and isinstance(a, Ref) and self.tables.layer(a.layer)[a.index].kind == BOOL:
                    self.ins(OP_ADDB, self.addr(a), self.tables.layer(a.layer)[a.index].true_index)
                else:
                    self.num(a)
                    self.ins(op)
            return NUM
        if isinstance(e, Neg):
            self.num(e.arg)
            self.ins(OP_NEG)
            return NUM
        if isinstance(e, Ite) and self.columns:
            self.bool(e.cond)
            kt = self.emit(e.then_)
            kf = self.emit(e.else_)
            self.ins(OP_SELECT)
            if kt != kf:
                if SYM in (kt, kf):
                    raise Unsupported("if-then-else mixes a term with a number")
                return NUM
            return kt
        if isinstance(e, Ite):
            self.bool(e.cond)
            hole = self.ins(OP_JF)
            kt = self.emit(e.then_)
            out = self.ins(OP_JMP)
            self.patch(hole, self.pos())
            kf = self.emit(e.else_)
            self.patch(out, self.pos())
            if kt != kf:
                if SYM in (kt, kf):
                    raise Unsupported("if-then-else mixes a term with a number")
                return NUM  # a truth value is its number already
            return kt
        if isinstance(e, Call):
            n = len(e.args)
            if e.fn in UNARY_CODES:
                if n != 1:
                    for a in e.args:
                        self.num(a)
                    raise Unsupported(f"{e.fn} takes one argument")
                self.num(e.args[0])
                self.ins(OP_CALL1, UNARY_CODES[e.fn])
                return NUM
            if e.fn in ("min", "max"):
                op = OP_MIN if e.fn == "min" else OP_MAX
                self.num(e.args[0])
                for a in e.args[1:]:
                    self.num(a)
                    self.ins(op)
                return NUM
            if e.fn in BINARY_OPS and n == 2:
                self.num(e.args[0])
                self.num(e.args[1])
                self.ins(BINARY_OPS[e.fn])
                return NUM
            raise Unsupported(f"unknown function {e.fn}/{n}")
        raise Unsupported(f"not an expression: {e!r}")

    def _bool_ref(self, e: Expr) -> bool:
        return isinstance(e, Ref) and self.tables.layer(e.layer)[e.index].kind == BOOL and not (
            self.subst and id(e) in self.subst)

    def _cmp(self, e: Cmp) -> None:
        op = e.op
        if isinstance(e.left, Ref) and isinstance(e.right, Const) and op in ("==", "!="):
            t = self.tables.layer(e.left.layer)[e.left.index]
            k = constant_index(t, e.right.value)
            self.ins(OP_EQK if op == "==" else OP_NEK, self.addr(e.left), k, t.size)
            return
        if op not in CMP_OPS:
            raise Unsupported(f"unknown comparison {op}")
        mark = len(self.code)
        kl = self.emit(e.left)
        left_end = len(self.code)
        kr = self.emit(e.right)
        if SYM in (kl, kr):
            if kl != kr:
                if op == "==":  # a term never equals a number: neither side is evaluated
                    self.truncate(mark)
                    self.ins(OP_CONST, self.const(0.0))
                    return
                right = self.code[left_end:]
                del self.code[left_end:]
                self.ins(OP_DEFK, KIND_CODES[kl])
                shift = len(self.code) - left_end
                self.code += _relocate(right, shift, HEADER + left_end)
                self.sums = [q + shift if q >= left_end else q for q in self.sums]
                self.ins(OP_DEFK, KIND_CODES[kr])
                self.ins(OP_AND2)
                return
            if op not in ("==", "!="):
                raise Unsupported(f"terms cannot be compared with {op}")
            self.ins(OP_SYMEQ if op == "==" else OP_SYMNE)
            return
        if kl == BOOL and kr == BOOL:
            self.ins(CMP_OPS[op])
            return
        k = _number(e.right)
        if k is not None:  # x op K
            self.truncate(left_end)
            self.ins(CMP_K[op], self.const(k))
            return
        self.ins(OP_NEN if op == "!=" else CMP_OPS[op])


_JUMPS = (OP_JF_KEEP, OP_JT_KEEP, OP_JF, OP_JMP, OP_JFV, OP_JFNV, OP_JTV, OP_JTNV)


_PUSH = {OP_BOOLREF, OP_EQK, OP_CONST, OP_CODEREF, OP_LOADP, OP_NEK, OP_DEFINED, OP_VARN, OP_SUMB}
_POP1 = {OP_ADD, OP_MUL, OP_SUB, OP_LT, OP_LE, OP_GT, OP_GE, OP_EQ, OP_NEN, OP_NE, OP_SYMEQ, OP_SYMNE, OP_AND2,
         OP_OR2, OP_DIV, OP_MIN, OP_MAX, OP_POW, OP_MOD, OP_FDIV, OP_LOGB}


def _depth(code: list[int]) -> int:
    """The deepest stack of jump-free code."""
    d = best = 0
    for p in range(0, len(code), 4):
        op = code[p]
        if op in _PUSH:
            d += 1
        elif op in _POP1:
            d -= 1
        elif op == OP_SELECT:
            d -= 2
        elif op in _JUMPS:
            raise AssertionError("the column form has no jumps")
        best = max(best, d)
    return best


def _number(e: Expr) -> float | None:
    """The float of a constant number or truth value (None for anything else)."""
    if isinstance(e, Const) and e.value is not UNDEF and (isinstance(e.value, bool) or is_numeric(e.value)):
        return float(e.value)
    return None


SHARE_LIMIT = 4000  # nodes of a probability searched for the earlier ones (beyond, no sharing)


def _shared(e: Expr, earlier: tuple) -> dict[int, int]:
    """Nodes of ``e`` equal to one of the ``earlier`` expressions (not constants or bare variables): id -> index."""
    wanted = [(i, x) for i, x in enumerate(earlier) if not isinstance(x, (Const, Ref))]
    if not wanted:
        return {}
    out: dict[int, int] = {}
    stack = [e]
    seen = 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > SHARE_LIMIT:
            return {}
        for i, x in wanted:
            if node is x or (type(node) is type(x) and node == x):
                out[id(node)] = i
                break
        else:
            stack.extend(node.children())
    return out


def _relocate(code: list[int], shift: int, origin: int) -> list[int]:
    """Instructions moved ``shift`` ints later: their jump targets (at or after ``origin``) follow."""
    out = list(code)
    for p in range(0, len(out), 4):
        if out[p] in _JUMPS and out[p + 1] >= origin:
            out[p + 1] += shift
    return out


def _reads_branches(reward: Reward) -> bool:
    for term in reward.terms:
        for e in (term.condition, term.value):
            if any(ref.layer in (Layer.INTERM, Layer.NEXT) for ref in refs(e)):
                return True
    return False


def translate(model: Model, tables: Tables | None = None, columns: bool = False, per_action: bool = False,
              rule_index: bool = True) -> Program:
    """The tables of ``model`` (raises :class:`Unsupported` where the code generator does).

    ``columns``: the jump-free form the batched step runs over many rows at once.
    ``per_action``: also every variable's decision list and the reward under each action, the rules and
    terms an action test rules out dropped (equal lists written once, the expressions shared): the
    enumeration's tables (:attr:`Program.branch_dep`, :attr:`Program.reward_at`), each list indexed by a
    state variable where that narrows its scan (:func:`_rule_index`; ``rule_index=False``: none).
    """
    tables = tables or Tables(model)
    ns, ni = len(model.state_vars), len(model.interm_vars)
    na, nact = len(model.action_vars), len(model.actions)
    w = _Writer(tables, ns, ni, columns)
    doms = [v.domain for v in model.action_vars]

    # decision lists, interm first: rules (int rows), outcomes; then the per-variable header
    cpd_rows: list[list[int]] = []
    rules: list[int] = []
    outs: list[int] = []  # relative offsets, fixed up below
    K = 1
    cpds = [(c, tables.interm[k], k) for k, c in enumerate(model.interm_cpds)]
    cpds += [(c, tables.state[j], j) for j, c in enumerate(model.next_cpds)]

    conjunctions: dict[int, list[int]] = {}  # condition's expression id -> its test
    action_tests = _ActionTests(model) if per_action else None
    indexes: dict = {}  # a decision list's variable tests -> its rule index (:func:`_rule_index`), variable
    narrowed: dict = {}  # (condition, indexed variable) -> its conjunction's table without that variable

    rule_rows: dict = {}  # (rule, target, conj) -> its row and variable tests (its outcomes written once)

    def rule_row(rule, t, conj: bool):
        """A rule's row (its outcomes written, once however many lists hold it) and its variable tests."""
        nonlocal outs
        key = (id(rule), id(t), conj)
        hit = rule_rows.get(key)
        if hit is not None and hit[0] is rule:
            return hit[1], hit[2]
        cond = w.expression(rule.condition, "bool")
        test = w.test(cond)
        if conj and test[0] != TEST_CONST and action_tests.exact(rule.condition) is not None:
            test = [TEST_CONST, 1, 0]  # (a test of the action only: the list holds the rule where it holds)
            tested = ()
        elif conj and test[0] == TEST_EVAL and isinstance(rule.condition, And) and len(rule.condition.args) <= MAX_CONJ:
            hit = conjunctions.get(cond)  # (one table per condition, however many lists hold its rule)
            if hit is None:
                hit = conjunctions[cond] = _conj_test(w, action_tests, rule.condition.args) or (test, ())
            test, tested = hit
        elif test[0] in (TEST_VAR, TEST_NVAR):
            tested = ((test[1], test[2], test[0] == TEST_NVAR),)
        else:
            tested = ()
        const = all(isinstance(o.prob, Const) and isinstance(o.value, Const) for o in rule.dist.outcomes)
        off = len(outs)
        if const:
            n = 0
            for o in rule.dist.outcomes:
                k = t.index_of_value(o.value.value)
                if k < 0:
                    raise Unsupported(f"a value outside the domain of {t.var}")
                p = float(o.prob.value)
                if p > 0:
                    outs += [k, w.const(p)]
                    n += 1
            row = [cond, RULE_CONST, n, off] + test
        else:
            for oi, o in enumerate(rule.dist.outcomes):
                if isinstance(o.value, Const):
                    k = t.index_of_value(o.value.value)
                    if k < 0:
                        raise Unsupported(f"a value outside the domain of {t.var}")
                    out = [VAL_CONST, k, 0, -1]
                else:
                    v = w.expression(o.value, "any")
                    vk = w.kind_of(o.value)
                    out = _value_mode(w, t, vk, _value_map(w, o.value, v, t)) + [v]
                outs += out + [w.expression(o.prob, "num", tuple(x.prob for x in rule.dist.outcomes[:oi]))]
            row = [cond, RULE_COMPUTED, len(rule.dist.outcomes), off] + test
        rule_rows[key] = (rule, row, tested)
        return row, tested

    def write(cpd, t, index, conj: bool = False, pos: int = 0) -> list[int]:
        """One decision list's rules and outcomes; its header row (``conj``: TEST_CONJ where it applies, and
        the list of position ``pos`` may be indexed by a variable set before it)."""
        nonlocal K, rules
        first = len(rules) // RULE_WIDTH
        tested = []  # per rule, its (addr, index, negated) variable tests (conj: the index below)
        for rule in cpd.rules:
            K = max(K, len(rule.dist.outcomes))
            row, tests = rule_row(rule, t, conj)
            rules += row
            tested.append(tests)
        d = cpd.default
        kind = _DEFAULTS[d.kind]
        arg = 0
        if d.kind is DefaultKind.PERSIST:
            arg = index
        elif d.kind is DefaultKind.UNDEF:
            arg = t.size
        elif d.kind is DefaultKind.VALUE:
            arg = t.index_of_value(d.value)
        ix, key = _rule_index(w, tested, indexes, pos) if conj and rule_index else (0, -1)
        if key >= 0:  # the index decides every test of its variable: the rules' conjunctions drop them
            for i, tests in enumerate(tested):
                q = RULE_WIDTH * (first + i)
                if rules[q + 4] == TEST_CONJ and any(a == key for a, _, _ in tests):
                    kept = [x for x in tests if x[0] != key]
                    hit = narrowed.get((rules[q], key))
                    if hit is None:
                        hit = narrowed[(rules[q], key)] = w.extra([conj_row(*x) for x in kept])
                    rules[q + 5], rules[q + 6] = hit, len(kept)
        return [first, len(cpd.rules), kind, arg, ix]

    for cpd, t, index in cpds:  # the model's own lists: rows 0 .. nv - 1
        cpd_rows.append(write(cpd, t, index))
    deps = None
    if per_action:  # then each action's: rows (a + 1) * nv + pos
        nv = len(cpds)
        per_pos = []  # per variable, each action's decision list: (header row, depths its rules read)
        undefined = model.may_be_undefined()[0]
        splits: dict = {}
        for pos, (cpd, t, index) in enumerate(cpds):
            reads_of = [_branch_depths(rule, ni) for rule in cpd.rules]
            written: dict = {}
            masks = [action_tests.mask(rule.condition) for rule in cpd.rules]
            of_action = []
            for a in range(nact):
                keep = tuple(i for i, m in enumerate(masks) if m >> a & 1)
                mine = tuple(action_tests.narrow(cpd.rules[i], a) for i in keep)
                if t.kind == BOOL:
                    mine = tuple(x for r in mine for x in _split_test_value(w, r, t, undefined, splits))
                key = tuple(map(id, mine))  # (narrow's rules live as long as action_tests)
                hit = written.get(key)
                if hit is None:
                    got = frozenset().union(*(reads_of[i] for i in keep))
                    hit = written[key] = (write(CPD(mine, cpd.default), t, index, True, pos), got)
                of_action.append(hit)
            per_pos.append(of_action)
        deps = []
        for a in range(nact):
            always = np.zeros(nv, dtype=np.int64)
            dependents: list[list[int]] = [[] for _ in range(nv)]
            for pos in range(nv):
                row, got = per_pos[pos][a]
                cpd_rows.append(list(row))
                for e in got:
                    if e >= pos:  # reads its own or a later variable: evaluated on every branch prefix
                        always[pos] = 1
                    else:
                        dependents[e].append(pos)
            ptr = np.zeros(nv + 1, dtype=np.int64)
            np.cumsum([len(x) for x in dependents], out=ptr[1:])
            idx = np.array([d for x in dependents for d in x], dtype=np.int64)
            deps.append(np.ascontiguousarray(np.concatenate([always, ptr, idx])))

    pre: list[int] = []  # per action: its precondition and the precondition's test
    for a in model.actions:
        e = w.expression(specialize(a.precondition, a.assignment, doms), "bool")
        pre += [e] + w.test(e)
    term = w.expression(model.terminal, "bool")

    def reward_rows(reward: Reward) -> list[int]:
        row = [MODE_ADDITIVE if reward.mode is RewardMode.ADDITIVE else MODE_FIRST, len(reward.terms)]
        for t in reward.terms:
            c, v = w.expression(t.condition, "bool"), w.expression(t.value, "num")
            row += [c, v] + w.test(c) + w.shortcut(v)
        return row

    rew = reward_rows(model.reward)
    trew = reward_rows(specialize_reward(model.terminal_reward, None, doms))
    reward_at = None
    if per_action:  # each action's reward after the model's (an offset relative to rew_off, fixed up below)
        reward_at = np.zeros(nact, dtype=np.int64)
        seen: dict = {}
        masks = [action_tests.mask(term.condition) for term in model.reward.terms]
        for a in range(nact):
            keep = tuple(i for i, m in enumerate(masks) if m >> a & 1)
            hit = seen.get(keep)
            if hit is None:
                hit = seen[keep] = len(rew)
                rew = rew + reward_rows(Reward(model.reward.mode, tuple(model.reward.terms[i] for i in keep)))
            reward_at[a] = hit

    # layout: header, code, extra tables, expressions, decision lists, rules, outcomes, preconditions, rewards
    code_end = HEADER + len(w.code)
    extra_off = code_end
    exprs_off = extra_off + len(w.I_extra)
    cpds_off = exprs_off + 2 * len(w.exprs)
    rules_off = cpds_off + CPD_WIDTH * len(cpd_rows)
    outs_off = rules_off + len(rules)
    pre_off = outs_off + len(outs)
    rew_off = pre_off + len(pre)
    trew_off = rew_off + len(rew)
    spec_off = trew_off + len(trew)
    size = spec_off + (nact if per_action else 0)
    I = np.zeros(size, dtype=np.int64)
    I[H_NS], I[H_NI], I[H_NA], I[H_NACT] = ns, ni, na, nact
    I[H_K], I[H_STACK] = K, (w.depth if columns else w.longest) + 1
    I[H_EXPRS], I[H_CPDS], I[H_PRE], I[H_TERM] = exprs_off, cpds_off, pre_off, term
    I[H_REW], I[H_TREW], I[H_NVALS] = rew_off, trew_off, 2 * ns + ni + na + 1
    for q in w.sums:  # their tables sit in the extra section
        w.code[q + 1] += extra_off
    I[HEADER:code_end] = w.code
    I[extra_off:exprs_off] = w.I_extra
    if w.exprs:
        I[exprs_off:cpds_off] = np.array(w.exprs, dtype=np.int64).ravel()
    rule_arr = np.array(rules, dtype=np.int64).reshape(-1, RULE_WIDTH)
    for r in range(rule_arr.shape[0]):
        rule_arr[r, 3] += outs_off
        if rule_arr[r, 4] == TEST_CONJ:  # its table sits in the extra section
            rule_arr[r, 5] += extra_off
    out_arr = np.array(outs, dtype=np.int64)
    # computed outcomes: the SYM and NUM modes point into the extra section (each rule's once: the lists
    # that hold a rule share its outcomes)
    fixed = set()
    for r in range(rule_arr.shape[0]):
        if rule_arr[r, 1] != RULE_COMPUTED:
            continue
        base = int(rule_arr[r, 3]) - outs_off
        if base in fixed:
            continue
        fixed.add(base)
        for i in range(int(rule_arr[r, 2])):
            o = base + OUT_WIDTH * i
            if out_arr[o] == VAL_SYM:
                out_arr[o + 1] += extra_off
            elif out_arr[o] in (VAL_NUM, VAL_NUMMAP):
                out_arr[o + 2] += extra_off
    for row in cpd_rows:
        row[0] = rules_off + RULE_WIDTH * row[0]
        if row[4]:  # a rule index (:func:`_rule_index`)
            row[4] += extra_off - 1
    if cpd_rows:
        I[cpds_off:rules_off] = np.array(cpd_rows, dtype=np.int64).ravel()
    I[rules_off:outs_off] = rule_arr.ravel()
    I[outs_off:pre_off] = out_arr
    I[pre_off:rew_off] = pre
    I[rew_off:trew_off] = rew
    I[trew_off:spec_off] = trew
    if per_action:
        I[H_SPEC] = spec_off
        I[spec_off:size] = reward_at + rew_off
    F = np.array(w.F if w.F else [0.0], dtype=np.float64)
    branch = ((False,) * nact if not _reads_branches(model.reward)  # (no action's terms can, then)
              else tuple(_reads_branches(specialize_reward(model.reward, a.assignment, doms)) for a in model.actions))
    if per_action:
        return Program(I, F, ni, ns, int(I[H_NVALS]), K, int(I[H_STACK]), branch, tuple(deps), reward_at + rew_off)
    return Program(I, F, ni, ns, int(I[H_NVALS]), K, int(I[H_STACK]), branch)


_TRUE_IS = Categorical((Outcome(Const(1.0), Const(True)),))
_FALSE_IS = Categorical((Outcome(Const(1.0), Const(False)),))


def _split_test_value(w: _Writer, rule: Rule, t, undefined: tuple, memo: dict) -> tuple:
    """A rule that sets a boolean variable to a test of current-state variables that are never undefined
    (``KronDelta(x ^ ~y)``, RDDL's frame of a moving object: a computed outcome, evaluated every time the
    rule fires) as the two constant rules it equals, ``(condition ^ x ^ ~y -> true)`` then ``(condition
    -> false)``: a conjunction of variable tests and a constant, no expression evaluated. The rule itself
    where it is not such a rule. Memoised by rule (the same objects for every action's list)."""
    hit = memo.get(id(rule))
    if hit is not None and hit[0] is rule:
        return hit[1]
    got = (rule,)
    outs = rule.dist.outcomes
    if len(outs) == 1 and isinstance(outs[0].prob, Const) and outs[0].prob.value == 1 \
            and t.index_of_value(True) >= 0 and t.index_of_value(False) >= 0:
        value = outs[0].value
        tests = value.args if isinstance(value, And) else (value,)
        if 0 < len(tests) <= MAX_CONJ and all(_defined_test(w, x, undefined) for x in tests):
            cond = rule.condition
            if isinstance(cond, Const) and cond.value is True:
                both = value if len(tests) > 1 else tests[0]
            else:
                both = And((cond.args if isinstance(cond, And) else (cond,)) + tuple(tests))
            got = (Rule(both, _TRUE_IS, rule.source), Rule(cond, _FALSE_IS, rule.source))
    memo[id(rule)] = (rule, got)
    return got


def _defined_test(w: _Writer, e: Expr, undefined: tuple) -> bool:
    """Whether ``e`` tests one current-state variable that is never undefined (:meth:`_Writer.var_test`)."""
    ref = e.arg if isinstance(e, Not) else e
    ref = ref.left if isinstance(ref, Cmp) else ref
    return (isinstance(ref, Ref) and ref.layer is Layer.CUR and not undefined[ref.index]
            and w.var_test(e) is not None)


class _ActionTests:
    """The actions under which a condition may hold, as a bit mask: an action test it is a conjunct of
    (``action == v``, as :class:`~..simplify.Specializer` folds it under the action's values) rules out
    the actions whose value differs; an ``or``, those all its operands rule out. A rule whose mask lacks
    an action cannot fire under it. Memoised by node (a model's nodes are shared)."""

    def __init__(self, model: Model):
        self.doms = [v.domain for v in model.action_vars]
        self.all = (1 << len(model.actions)) - 1
        # per action variable, per value index: the mask of the actions with that value
        self.by_value: list[dict[int, int]] = [{} for _ in model.action_vars]
        for a, action in enumerate(model.actions):
            for i, k in enumerate(action.assignment):
                self.by_value[i][k] = self.by_value[i].get(k, 0) | (1 << a)
        self.memo: dict[int, tuple[Expr, int]] = {}
        self.literals: dict[int, tuple[Expr, int | None]] = {}
        self.exacts: dict[int, tuple[Expr, int | None]] = {}
        self.plans: dict[int, tuple] = {}  # :meth:`narrow`'s, per condition
        self.narrowed: dict[tuple, tuple[Rule, Rule]] = {}
        self.nodes: dict[tuple, tuple] = {}  # :meth:`_node`'s

    def narrow(self, rule: Rule, a: int) -> Rule:
        """``rule`` under action ``a`` with the action tests of its top-level ``or`` decided: an operand that
        cannot hold under ``a`` left out, and of an ``and`` operand the conjuncts of action variables that
        hold under it (``or(and(move-east, x), and(move-west, y))`` is ``x`` under move-east: one variable
        test where the action's list would evaluate the whole). The same rule where nothing is left out;
        one rule per outcome of those tests, which the actions alike share (so do their lists). Its value
        under ``a`` is the original's (its operands are pure where the masks say they cannot hold)."""
        cond = rule.condition
        if not isinstance(cond, Or):
            return rule
        plan = self.plans.get(id(cond))
        if plan is None or plan[0] is not cond:
            ops = []
            for x in cond.args:
                conj = [(y, self.exact(y)) for y in x.args] if isinstance(x, And) else None
                ops.append((x, self.mask(x), conj))
            plan = self.plans[id(cond)] = (cond, ops)
        args: list[Expr] = []
        seen: set[int] = set()
        new = None
        for x, m, conj in plan[1]:
            if not m >> a & 1:
                continue
            if conj is not None:
                kept = tuple(y for y, e in conj if e is None or not e >> a & 1)
                if not kept:  # this operand holds under a: so does the or
                    new = TRUE
                    break
                if len(kept) < len(x.args):
                    x = kept[0] if len(kept) == 1 else self._node(And, kept)
            if id(x) not in seen:  # (an operand twice, as or(x, and(a1, x)) under a1: once)
                seen.add(id(x))
                args.append(x)
        if new is None:
            if not args:
                return rule  # (masked out under a: the list leaves it out)
            new = args[0] if len(args) == 1 else self._node(Or, tuple(args))
        if new is cond:
            return rule
        key = (id(rule), id(new))  # (the nodes are canonical: the actions alike share the rule, and its row)
        hit = self.narrowed.get(key)
        if hit is not None and hit[0] is rule:
            return hit[1]
        got = Rule(new, rule.dist, rule.source)
        self.narrowed[key] = (rule, got)
        return got

    def _node(self, kind, args: tuple) -> Expr:
        """One ``kind(args)`` node per tuple of operands (by identity), however many rules and actions make it."""
        key = (kind, tuple(map(id, args)))
        hit = self.nodes.get(key)
        if hit is None:
            hit = self.nodes[key] = (args, kind(args))  # (args kept: their ids stay theirs)
        return hit[1]

    def mask(self, cond: Expr) -> int:
        hit = self.memo.get(id(cond))
        if hit is not None and hit[0] is cond:
            return hit[1]
        got = self.exact(cond)  # (write() relies on it: a rule of the action only is kept where it holds)
        if got is not None:
            self.memo[id(cond)] = (cond, got)
            return got
        got = self.all
        if isinstance(cond, And):
            for x in cond.args:
                got &= self.mask(x)
        elif isinstance(cond, Or):
            if cond.args:
                got = 0
                for x in cond.args:
                    got |= self.mask(x)
        self.memo[id(cond)] = (cond, got)
        return got

    def exact(self, cond: Expr) -> int | None:
        """The exact mask of a condition of action variables only (:meth:`literal`s under and, or, not),
        else None: under an action its mask keeps, such a condition holds."""
        hit = self.exacts.get(id(cond))
        if hit is not None and hit[0] is cond:
            return hit[1]
        got = self._exact(cond)
        self.exacts[id(cond)] = (cond, got)
        return got

    def _exact(self, cond: Expr) -> int | None:
        got = self.literal(cond)
        if got is not None:
            return got
        if isinstance(cond, Not):
            got = self.exact(cond.arg)
            return None if got is None else self.all & ~got
        if isinstance(cond, (And, Or)):
            masks = [self.exact(x) for x in cond.args]
            if not masks or any(m is None for m in masks):
                return None
            got = masks[0]
            for m in masks[1:]:
                got = got & m if isinstance(cond, And) else got | m
            return got
        return None

    def literal(self, cond: Expr) -> int | None:
        """The exact mask of a test of one action variable (``a``, ``a == v``, their negations), else None."""
        hit = self.literals.get(id(cond))
        if hit is not None and hit[0] is cond:
            return hit[1]
        got = self._literal(cond)
        self.literals[id(cond)] = (cond, got)
        return got

    def _literal(self, cond: Expr) -> int | None:
        if isinstance(cond, Not):
            got = self.literal(cond.arg)
            return None if got is None else self.all & ~got
        if _action_ref(cond) and self.doms[cond.index] and all(isinstance(v, bool) for v in self.doms[cond.index]):
            return self._equal(cond.index, True)
        if isinstance(cond, Cmp) and cond.op == "==":
            if _action_ref(cond.left) and isinstance(cond.right, Const):
                return self._equal(cond.left.index, cond.right.value)
            if _action_ref(cond.right) and isinstance(cond.left, Const):
                return self._equal(cond.right.index, cond.left.value)
        return None

    def _equal(self, i: int, v) -> int:
        got = 0
        if v is UNDEF:
            return 0
        for k, actions in self.by_value[i].items():
            value = self.doms[i][k]
            try:
                same = value is not UNDEF and value == v
            except TypeError:
                same = False
            if same:
                got |= actions
        return got


def _conj_test(w: _Writer, action_tests: _ActionTests, args) -> list[int] | None:
    """A per-action list's condition ``and(args)`` as (TEST_CONJ, table, n), or None where an operand is
    not a variable test.

    A test of an action variable is left out: the list holds the rule only under the actions its
    :meth:`_ActionTests.mask` keeps, where such a conjunct holds. The others are ordered by how rarely
    they hold (``x == k`` of a variable of d values about 1/d of the time, ``x != k`` 1 - 1/d: stable
    among equals), so a rule that does not fire is left at its first test more often; the conjunction is
    pure, so its order does not change its value.
    """
    rows = []
    for x in args:
        got = w.var_test(x)
        if got is None or not (0 <= got[0] < 2 ** 31 and 0 <= got[1] < 2 ** 30):  # (conj_row's range)
            return None
        ref = x.arg if isinstance(x, Not) else x
        ref = ref.left if isinstance(ref, Cmp) else ref
        if ref.layer is Layer.ACTION and action_tests.literal(x) is not None:
            continue
        size = max(w.tables.layer(ref.layer)[ref.index].size, 2)
        rows.append((1 - 1 / size if got[2] else 1 / size, got))
    rows.sort(key=lambda r: r[0])
    tests = tuple(r[1] for r in rows)
    return [TEST_CONJ, w.extra([conj_row(a, k, neg) for a, k, neg in tests]), len(rows)], tests


def conj_row(addr: int, index: int, negated: bool) -> int:
    """A TEST_CONJ table's entry: the variable's address (< 2^31), the value index (< 2^30), negated."""
    return (addr << 32) | (index << 1) | int(negated)


# a decision list of the enumeration with at least this many rules is indexed by a state variable's value
# when that leaves at most this share of its rules to scan (on average over the variable's values)
INDEX_RULES, INDEX_SHARE = 3, 0.6


def _rule_index(w: _Writer, tested, memo: dict, pos: int) -> tuple[int, int]:
    """The extra-section offset (relative; 0: none) of a decision list's index by one state variable, and
    that variable's address (-1: none).

    ``tested``: per rule, the (addr, index, negated) variable tests its condition is the conjunction of
    (empty: it is tested otherwise). For each value v of the variable X chosen, the rules a row with X = v
    can fire (those that do not test X against another value, in their order): first match scans only
    them and finds the same rule, and the rules' tests of X hold there (the caller drops them). The
    table: [X's address, n values (its domain and the undefined value), n + 1 offsets from the table's
    start, then per value its rules' numbers in the list].
    X is the variable most rules test for a value among those a row of the enumeration has set when it
    reads the list of position ``pos`` (interm first): the current state's, and the intermediate and
    next-state ones of the positions before it (on the branch so far, or their defaults); lists with the
    same tests and position share a table.
    """
    n = len(tested)
    if n < INDEX_RULES:
        return 0, -1
    key = (tuple(tested), pos)
    hit = memo.get(key)
    if hit is not None:
        return hit
    count: dict[int, int] = {}
    for tests in tested:
        for a, _, neg in tests:
            if not neg and (a < w.ns or a - w.ns < pos):  # (a branch variable's position: its address - ns)
                count[a] = count.get(a, 0) + 1
    got = (0, -1)
    if count:
        a = max(sorted(count), key=count.get)
        size = _var_table(w, a).size + 1
        per_value: list[list[int]] = [[] for _ in range(size)]
        for i, tests in enumerate(tested):
            allowed = None  # the values of X under which rule i may fire (None: any)
            for b, k, neg in tests:
                if b == a:
                    mine = {k} if not neg else set(range(size)) - {k}
                    allowed = mine if allowed is None else allowed & mine
            for v in (range(size) if allowed is None else sorted(allowed)):
                per_value[v].append(i)
        if sum(len(x) for x in per_value) <= INDEX_SHARE * n * size:
            ptr = [2 + size + 1]
            for x in per_value:
                ptr.append(ptr[-1] + len(x))
            got = w.index_table([a, size] + ptr + [i for x in per_value for i in x]), a
    memo[key] = got
    return got


def _var_table(w: _Writer, a: int):
    """The table of the current-state, intermediate or next-state variable at address ``a``."""
    if a < w.ns:
        return w.tables.state[a]
    if a < w.ns + w.ni:
        return w.tables.interm[a - w.ns]
    return w.tables.state[a - w.ns - w.ni]


def _action_ref(e: Expr) -> bool:
    return isinstance(e, Ref) and e.layer is Layer.ACTION


def _branch_depths(rule, ni: int) -> frozenset:
    """The depths (intermediates first, then next-state variables) of the branch values a rule reads."""
    got = set()
    stack = [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]
    while stack:  # (refs' nodes without its generators: translate reads every rule of the model)
        node = stack.pop()
        if isinstance(node, Ref):
            if node.layer is Layer.INTERM:
                got.add(node.index)
            elif node.layer is Layer.NEXT:
                got.add(ni + node.index)
        elif not isinstance(node, Const):
            stack.extend(node.children())
    return frozenset(got)


def _value_mode(w: _Writer, t, vk: str, mapped: list[int] | None = None) -> list[int]:
    """How a computed value becomes the variable's index: (mode, a, b), as codegen's ``_index_code``
    (``mapped``: :func:`_value_map`'s table, for VAL_NUMMAP)."""
    if t.kind == SYM:
        if vk != SYM:
            raise Unsupported(f"a number is assigned to {t.var}, whose values are terms")
        at = w.sym_tables.get(id(t))  # (one table a variable: it is as long as the model's symbols)
        if at is None:
            at = w.sym_tables[id(t)] = w.extra(t.sym_to_index)
        return [VAL_SYM, at, len(t.sym_to_index)]
    if vk == SYM:
        raise Unsupported(f"a term is assigned to {t.var}")
    if t.kind == BOOL:
        fi = t.var.domain.index(False) if False in t.var.domain else -1
        return [VAL_BOOL, t.true_index, fi]
    srt = len(w.F)
    w.F.extend(float(x) for x in t.num_sorted)
    order = [t.size] + [int(x) for x in t.num_order]  # the size, then the order
    if mapped is not None:
        return [VAL_NUMMAP, srt, w.extra(order + mapped)]
    return [VAL_NUM, srt, w.extra(order)]


_MAP_OPS = {OP_ADDK: lambda x, k: x + k, OP_SUBK: lambda x, k: x - k, OP_RSUBK: lambda x, k: k - x,
            OP_MULK: lambda x, k: x * k}
_MAP_SIZE = 4096  # value indices of the variable read, at most


def _value_map(w: _Writer, e: Expr, eid: int, t) -> list[int] | None:
    """[address, then per value index of the one variable ``e`` reads, the index in ``t`` of what ``e``
    computes there (-1: outside its domain)]; None unless ``e``'s code reads that variable's value, then
    adds, subtracts or multiplies constants. The same float operations as the stack machine's, so the
    same index as evaluating and searching (the first equal sorted value; NaN, undefined, finds none)."""
    if t.kind != NUM:
        return None
    code = w.instructions(eid)
    used = list(refs(e))
    if len(used) != 1 or code[0][0] != OP_CODEREF or any(c[0] not in _MAP_OPS for c in code[1:]):
        return None
    ref = used[0]
    src = w.tables.layer(ref.layer)[ref.index]
    if src.kind != NUM or code[0][1] != w.addr(ref) or len(src.codes) > _MAP_SIZE:
        return None
    first: dict = {}
    for x, k in zip(t.num_sorted.tolist(), t.num_order.tolist()):
        first.setdefault(x, int(k))
    out = [code[0][1]]
    for i in range(len(src.codes)):
        x = w.F[code[0][2] + i]
        for op, k, _, _ in code[1:]:
            x = _MAP_OPS[op](x, w.F[k])
        out.append(first.get(x, -1))  # (NaN is never a key's equal)
    return out


def draw_runs(program: Program) -> tuple[tuple[int, int, bool], ...] | None:
    """The variable positions (interm first) whose uniform a step reads, as runs ``(lo, hi, drawn)``; None
    when every position's is read.

    A variable whose rules all have one outcome (a constant rule's outcomes of positive probability, a
    computed rule's outcomes) takes it whatever its uniform: its draw is skipped over, not read
    (:meth:`~..sampler.FactoredSampler.step`), the same stream consumed.
    """
    I = program.I
    nv = program.n_interm + program.n_next
    drawn = []
    for pos in range(nv):
        c = int(I[H_CPDS]) + CPD_WIDTH * pos
        first, count = int(I[c]), int(I[c + 1])
        drawn.append(any(int(I[first + RULE_WIDTH * i + 2]) >= 2 for i in range(count)))
    if all(drawn):
        return None
    runs: list[tuple[int, int, bool]] = []
    for pos, d in enumerate(drawn):
        if runs and runs[-1][2] == d:
            runs[-1] = (runs[-1][0], pos + 1, d)
        else:
            runs.append((pos, pos + 1, d))
    return tuple(runs)
