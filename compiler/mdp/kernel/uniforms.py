"""A batched step's uniforms: numpy's stream, drawn only where a step reads them, and faster.

``rng.random((variables, rows))`` is what the interpreter draws for a step
(:meth:`~..sampler.FactoredSampler.step`). :func:`draw` returns the same
numbers where the kernel reads them and leaves the generator in the same
state, cheaper:

* the rows of variables whose every rule has one outcome are skipped over
  (:func:`.tables.draw_runs`), the generator advanced past them;
* on numpy's default bit generator (PCG64) the table-driven evaluator fills
  the rest (:func:`.vm` ``pcg64_fill``: numpy's multiply and output
  functions, four lanes at once): 2.2 ns a double where numpy's ``random``
  (a call through a function pointer each) takes 4.1 here.
"""

from __future__ import annotations

import numpy as np

MASK = (1 << 128) - 1
MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645  # PCG64's (numpy's PCG_DEFAULT_MULTIPLIER_128)
SKIPPABLE = (np.random.PCG64, np.random.PCG64DXSM)  # one 64-bit output a double, and advance(delta)
MIN_FILL = 4096  # draws from which the compiled fill beats numpy's (it gets and sets the generator's state)
_LOW = (1 << 64) - 1
_JUMPS: dict[tuple[int, int], tuple[int, int]] = {}  # (steps, increment) -> the jump (a batch's sizes recur)


def jump(k: int, mult: int, plus: int) -> tuple[int, int]:
    """(A, C) with ``k`` steps of the LCG ``s -> mult * s + plus`` (mod 2**128) equal to ``s -> A * s + C``
    (numpy's ``pcg_advance_lcg_128``)."""
    acc_mult, acc_plus = 1, 0
    while k > 0:
        if k & 1:
            acc_mult = acc_mult * mult & MASK
            acc_plus = (acc_plus * mult + plus) & MASK
        plus = (mult + 1) * plus & MASK
        mult = mult * mult & MASK
        k >>= 1
    return acc_mult, acc_plus


def draw(rng, shape: tuple[int, int], runs=None, fill=None) -> tuple[np.ndarray, dict | None]:
    """``rng.random(shape)`` where a step reads it (``runs``: :func:`.tables.draw_runs`, None: every row) and
    the generator left as that call leaves it; ``fill``: the evaluator's ``pcg64_fill`` (None: numpy draws).
    Also the generator's state before where the rows were not all drawn by numpy in one call (None where
    they were): a caller that needs every row (the interpreter) restores it and draws them.
    """
    bits = getattr(rng, "bit_generator", None)
    if not isinstance(rng, np.random.Generator):
        return rng.random(shape), None
    rows, n = shape
    if fill is not None and type(bits) is np.random.PCG64 and rows * n >= MIN_FILL:
        return _filled(bits, shape, runs, fill)
    if runs is None or type(bits) not in SKIPPABLE:
        return rng.random(shape), None
    saved = bits.state
    u = np.empty(shape)  # a skipped row is never read
    for lo, hi, drawn in runs:
        if drawn:
            rng.random(out=u[lo:hi])
        else:
            bits.advance((hi - lo) * n)
    return u, saved


def _filled(bits, shape, runs, fill) -> tuple[np.ndarray, dict]:
    state = bits.state
    saved = dict(state, state=dict(state["state"]))
    s, inc = state["state"]["state"], state["state"]["inc"]
    key = fill_key(s, inc)
    u = np.empty(shape)  # a skipped row is never read
    n = shape[1]
    for lo, hi, drawn in runs or ((0, shape[0], True),):
        if drawn:
            key[0], key[1] = s >> 64, s & _LOW
            fill(key, u[lo:hi].reshape(-1))
            s = int(key[0]) << 64 | int(key[1])
        else:
            a, c = _jump((hi - lo) * n, inc)
            s = (a * s + c) & MASK
    state["state"]["state"] = s
    bits.state = state
    return u, saved


def _jump(k: int, inc: int) -> tuple[int, int]:
    got = _JUMPS.get((k, inc))
    if got is None:
        if len(_JUMPS) >= 256:
            _JUMPS.clear()
        got = _JUMPS[k, inc] = jump(k, MULTIPLIER, inc)
    return got


def pcg_key(rng) -> np.ndarray | None:
    """numpy's PCG64 state of ``rng`` as the evaluator's ``pcg64_fill`` reads it (its state, increment,
    multiplier and four-step jump); None for another generator. :func:`pcg_store` puts it back."""
    if not isinstance(rng, np.random.Generator) or type(rng.bit_generator) is not np.random.PCG64:
        return None
    state = rng.bit_generator.state["state"]
    return fill_key(state["state"], state["inc"])


def fill_key(s: int, inc: int) -> np.ndarray:
    """``pcg64_fill``'s key of the PCG64 state ``s`` and increment ``inc`` (each word as (high, low))."""
    lanes = _jump(4, inc)
    return np.array([s >> 64, s & _LOW, inc >> 64, inc & _LOW, MULTIPLIER >> 64, MULTIPLIER & _LOW,
                     lanes[0] >> 64, lanes[0] & _LOW, lanes[1] >> 64, lanes[1] & _LOW], dtype=np.uint64)


def pcg_store(rng, key: np.ndarray) -> None:
    """``rng`` left where the draws from :func:`pcg_key`'s ``key`` have taken its stream."""
    bits = rng.bit_generator
    state = bits.state
    state["state"]["state"] = int(key[0]) << 64 | int(key[1])
    bits.state = state
