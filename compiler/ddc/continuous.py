"""DC's continuous (and countable) distributions: sampling and densities for the lazy path.

The argument conventions are those of DC/HYPE's ``distributionalclause.pl``
and its GSL bindings, so a HYPE domain means here what it means there:

| term | distribution | value |
|---|---|---|
| ``gaussian(M, V)`` | normal with mean M and **variance** V (V = 0: the point M) | float |
| ``gaussian([M1,..,Mn], [C11,..,C1n,..,Cnn])`` | multivariate normal, covariance row-major | n-tuple (a float when n = 1) |
| ``indepGaussians([(Ms1, Cs1), ...])`` | independent blocks, each ``gaussian(Ms, Cs)`` | the blocks' values concatenated |
| ``contUniform(A, B)``, ``uniform(A, B)`` | uniform on [A, B] | float |
| ``contUniform([(A1,B1), ...])``, ``contUniform(A,B,C,D[,E,F[,G,H]])`` | independent uniforms | tuple |
| ``beta(A, B)`` | beta, shapes A, B | float |
| ``gamma(A, B)`` | gamma, **shape** A, **scale** B (GSL's ``gsl_ran_gamma``: mean A*B) | float |
| ``invgamma(A, B)`` | 1/X for X ~ gamma(shape A, scale 1/B) | float |
| ``poisson(L)`` | Poisson with mean L (``density`` is the mass function) | int |
| ``student(Nu)``, ``student(Nu, M, V)`` | Student's t; M + sqrt(V) * t | float |
| ``exponential(L)`` | exponential with **rate** L (not in DC; ProbLog's convention) | float |
| ``dirichlet([A1, ..])`` | Dirichlet | tuple |
| ``gaussian_cutmin(M, V, L)`` / ``gaussian_cutmax(M, V, L)`` | max(X, L) / min(X, L), X ~ gaussian(M, V): censored, a point mass at L | float |
| ``gaussian_cutmin(Ms, Cs, (A1,..,An,C))`` / ``..cutmax..`` | gaussian(Ms, Cs) truncated to A.x >= C / A.x =< C | as gaussian/2 |
| ``indepGaussians_cutmin([(Ms,Cs),..], [Line1,..])`` / ``..cutmax..`` | independent truncated blocks | tuple |

HYPE draws the truncated variants by rejection; here the linear cut is drawn
exactly (the cut coordinate from its truncated normal, the rest from the
Gaussian conditional on it), so a cut that keeps little mass does not loop,
and the density is the truncated density (the Gaussian's, divided by the
mass the cut keeps). The density of a censored variant is the Gaussian's pdf
on the side of the limit it keeps and the point mass at the limit, i.e. with
respect to Lebesgue measure plus a unit mass at L; a zero-variance
Gaussian's density is 1 at its mean (a point mass). ``normal``, ``laplace``,
``logNormal``, ``weibull``, ``cauchy`` are refused by name (DC has none of
them; its normal distribution is ``gaussian``). Arguments may be arithmetic expressions
(evaluated as by ``is``); a bad argument (negative variance, a covariance that
is not symmetric positive semi-definite, a wrong arity, an unbound or
non-numeric value) is a :class:`~symbio.errors.GroundingError` at the
argument's place, else the clause's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import importlib

import numpy as np


class _OnFirstUse:
    """A module imported when one of its names is first read (then kept as an attribute here).

    scipy.special and scipy.stats take 1-2 s to import. This module is
    imported by the lazy path's distributions whatever the program, and by
    ``symbio solve``'s path choice on every DDC domain; only a program with a
    continuous distribution should pay for scipy.
    """

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        value = getattr(importlib.import_module(self._name), attr)
        setattr(self, attr, value)
        return value


special = _OnFirstUse("scipy.special")
stats = _OnFirstUse("scipy.stats")

from ...errors import GroundingError, Location
from .prolog.builtins import evaluate
from .prolog.terms import NOWHERE, Atom, Number, Struct, Term, Var, list_items, location, to_text

__all__ = ["Dist", "is_continuous", "make", "SUPPORTED"]

# functor -> the arities make() accepts (for is_continuous and the arity message)
SUPPORTED: dict[str, tuple[int, ...]] = {
    "gaussian": (2,),
    "indepGaussians": (1,),
    "contUniform": (1, 2, 4, 6, 8),
    "uniform": (2,),
    "beta": (2,),
    "gamma": (2,),
    "invgamma": (2,),
    "poisson": (1,),
    "student": (1, 3),
    "exponential": (1,),
    "dirichlet": (1,),
    "gaussian_cutmin": (3,),
    "gaussian_cutmax": (3,),
    "indepGaussians_cutmin": (2,),
    "indepGaussians_cutmax": (2,),
}

# names DC or other dialects use that symbio does not sample: a clear refusal, not "unknown distribution"
_UNSUPPORTED = {"normal", "laplace", "logNormal", "lognormal", "weibull", "cauchy", "uniform_real", "contuniform"}

_TOL = 1e-9
MAX_ITEMS = 10_000   # numbers in one list argument (a covariance of a 100-dimensional Gaussian)


def is_continuous(term: Term) -> bool:
    """Whether ``term`` names a distribution this module samples (or refuses by name).

    ``uniform/1`` (a finite list) and ``uniform(A:B)`` are finite and belong to
    :mod:`.dist`; ``uniform/2`` is the continuous range.
    """
    if not isinstance(term, Struct):
        return False
    if term.functor == "uniform":
        return len(term.args) == 2
    return term.functor in SUPPORTED or term.functor in _UNSUPPORTED


# --- the distributions ---------------------------------------------------------------------------


class Dist:
    """A distribution with ``sample(rng)``, ``density(x)`` and ``logdensity(x)``.

    ``dim`` is the number of coordinates of a value (1: a float or an int,
    more: a tuple of floats); ``discrete`` says ``density`` is a mass function.
    ``draw(rng, n)`` returns n values at once as an array (shape (n,) or (n, dim)).
    """

    dim: int = 1
    discrete: bool = False

    @property
    def text(self) -> str:
        """The distribution term as written (resolved), for messages; computed on demand."""
        src = self.__dict__.get("_src")
        if src is None:
            return type(self).__name__
        term, deref = src
        text = to_text(_resolve(term, deref))
        return text if len(text) <= 60 else text[:40] + f"...({len(text)} characters)"

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        raise NotImplementedError

    def _logpdf(self, x: np.ndarray) -> float:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator):
        v = self.draw(rng, 1)[0]
        if self.dim == 1:
            return int(v) if self.discrete else float(v)
        return tuple(float(c) for c in v)

    def logdensity(self, x) -> float:
        vec = _as_vector(x, self.dim)
        if vec is None:
            return -math.inf
        return float(self._logpdf(vec))

    def density(self, x) -> float:
        return math.exp(self.logdensity(x))

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.text}>"


@dataclass(frozen=True, eq=False, repr=False)
class _Univariate(Dist):
    """A univariate law as two closures: ``sampler(rng, n)`` (numpy's Generator) and
    ``logpdf(v)`` (closed form on scipy.special; tests check both against scipy.stats,
    whose frozen objects cost some 100 us a density where these cost 1)."""

    sampler: object
    logpdf: object
    discrete: bool = False

    def draw(self, rng, n):
        return np.asarray(self.sampler(rng, n))

    def sample(self, rng):
        v = self.sampler(rng, None)
        return int(v) if self.discrete else float(v)

    def _logpdf(self, x):
        v = float(x[0])
        if self.discrete and v != math.floor(v):
            return -math.inf
        return self.logpdf(v)

    def logdensity(self, x) -> float:
        if (type(x) is float or type(x) is int) and x == x:
            if self.discrete and x != math.floor(x):
                return -math.inf
            return float(self.logpdf(x))
        return super().logdensity(x)


_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


@dataclass(frozen=True, eq=False, repr=False)
class _Normal(Dist):
    """gaussian(M, V), V > 0: numpy's normal draws, the closed-form log-density (the lazy path's hot case)."""

    mean: float
    sd: float

    def draw(self, rng, n):
        return rng.normal(self.mean, self.sd, size=n)

    def sample(self, rng):
        return float(rng.normal(self.mean, self.sd))

    def _logpdf(self, x):
        z = (x[0] - self.mean) / self.sd
        return -0.5 * z * z - math.log(self.sd) - _LOG_SQRT_2PI

    def logdensity(self, x) -> float:
        if (type(x) is float or type(x) is int) and x == x:
            z = (x - self.mean) / self.sd
            return -0.5 * z * z - math.log(self.sd) - _LOG_SQRT_2PI
        return super().logdensity(x)


@dataclass(frozen=True, eq=False, repr=False)
class _Uniform(Dist):
    low: float
    high: float

    def draw(self, rng, n):
        return rng.uniform(self.low, self.high, size=n)

    def sample(self, rng):
        return float(rng.uniform(self.low, self.high))

    def _logpdf(self, x):
        return -math.log(self.high - self.low) if self.low <= x[0] <= self.high else -math.inf

    def logdensity(self, x) -> float:
        if (type(x) is float or type(x) is int) and x == x:
            return -math.log(self.high - self.low) if self.low <= x <= self.high else -math.inf
        return super().logdensity(x)


@dataclass(frozen=True, eq=False, repr=False)
class _Point(Dist):
    """A point mass (a zero-variance Gaussian): density 1 at the point, 0 elsewhere."""

    point: tuple

    @property
    def dim(self):
        return len(self.point)

    def draw(self, rng, n):
        p = np.asarray(self.point, dtype=float)
        return np.full(n, p[0]) if len(p) == 1 else np.tile(p, (n, 1))

    def _logpdf(self, x):
        return 0.0 if np.allclose(x, self.point, rtol=0, atol=1e-12) else -math.inf


@dataclass(frozen=True, eq=False, repr=False)
class _Gaussian(Dist):
    """A multivariate normal (possibly singular: scipy's allow_singular)."""

    mean: np.ndarray
    cov: np.ndarray

    @property
    def dim(self):
        return len(self.mean)

    @cached_property
    def _chol(self) -> np.ndarray | None:
        """The Cholesky factor of a positive definite covariance, None for a singular one."""
        try:
            return np.linalg.cholesky(self.cov)
        except np.linalg.LinAlgError:
            return None

    @cached_property
    def _factor(self) -> np.ndarray:
        chol = self._chol
        return chol if chol is not None else _factor(self.cov)

    @cached_property
    def _logz(self) -> float:
        return -0.5 * self.dim * math.log(2 * math.pi) - float(np.sum(np.log(np.diag(self._chol))))

    @cached_property
    def _frozen(self):
        return stats.multivariate_normal(self.mean, self.cov, allow_singular=True)

    def draw(self, rng, n):
        out = self.mean + rng.standard_normal((n, self.dim)) @ self._factor.T
        return out[:, 0] if self.dim == 1 else out

    def _logpdf(self, x):
        chol = self._chol
        if chol is None:        # singular: scipy's density on the support's subspace
            return self._frozen.logpdf(x)
        z = np.linalg.solve(chol, x - self.mean)
        return self._logz - 0.5 * float(z @ z)


def _factor(cov: np.ndarray) -> np.ndarray:
    """A with A A^T = cov, for a positive semi-definite cov (eigh: singular covariances too)."""
    w, v = np.linalg.eigh(cov)
    return v * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True, eq=False, repr=False)
class _Product(Dist):
    """Independent blocks, their values concatenated (indepGaussians, contUniform of several ranges)."""

    parts: tuple

    @property
    def dim(self):
        return sum(p.dim for p in self.parts)

    def draw(self, rng, n):
        cols = [p.draw(rng, n).reshape(n, p.dim) for p in self.parts]
        out = np.concatenate(cols, axis=1)
        return out[:, 0] if out.shape[1] == 1 else out

    def _logpdf(self, x):
        total, i = 0.0, 0
        for p in self.parts:
            total += p._logpdf(x[i:i + p.dim])
            i += p.dim
            if total == -math.inf:
                break
        return total


@dataclass(frozen=True, eq=False, repr=False)
class _Censored(Dist):
    """max(X, L) (``low``) or min(X, L) of a univariate normal: a pdf on one side, a mass at L."""

    mean: float
    sd: float
    limit: float
    low: bool

    def draw(self, rng, n):
        x = rng.normal(self.mean, self.sd, size=n)
        return np.maximum(x, self.limit) if self.low else np.minimum(x, self.limit)

    def _logpdf(self, x):
        v, m, s, lim = float(x[0]), self.mean, self.sd, self.limit
        if v == lim:   # the mass max(X, L) (min(X, L)) puts on L
            return float(special.log_ndtr((lim - m) / s if self.low else (m - lim) / s))
        if (v < lim) if self.low else (v > lim):
            return -math.inf
        z = (v - m) / s
        return -0.5 * z * z - math.log(s) - _LOG_SQRT_2PI


@dataclass(frozen=True, eq=False, repr=False)
class _LinearCut(Dist):
    """A Gaussian truncated to a.x >= c (``low``) or a.x =< c, drawn exactly (no rejection)."""

    mean: np.ndarray
    cov: np.ndarray
    a: np.ndarray
    c: float
    low: bool

    @property
    def dim(self):
        return len(self.mean)

    @property
    def _s(self):
        mu = float(self.a @ self.mean)
        var = float(self.a @ self.cov @ self.a)
        return mu, math.sqrt(max(var, 0.0))

    @cached_property
    def _kept(self) -> float:
        return self._log_kept()

    @cached_property
    def _frozen(self):
        return stats.multivariate_normal(self.mean, self.cov, allow_singular=True)

    def _log_kept(self) -> float:
        mu, sd = self._s
        if sd == 0:
            return 0.0 if self._inside(mu) else -math.inf
        return stats.norm.logsf(self.c, mu, sd) if self.low else stats.norm.logcdf(self.c, mu, sd)

    def _inside(self, s) -> bool:
        return s >= self.c if self.low else s <= self.c

    def draw(self, rng, n):
        y = self.mean + rng.standard_normal((n, self.dim)) @ _factor(self.cov).T
        mu, sd = self._s
        if sd > 0:
            # the cut coordinate s = a.x by the inverse cdf of its truncated normal, drawn in the
            # lower tail (mirrored for a lower bound) so that a cut far in the tail stays accurate
            b = (self.c - mu) / sd
            edge = -b if self.low else b
            z = special.ndtri((1.0 - rng.uniform(size=n)) * special.ndtr(edge))
            s = mu + sd * (-z if self.low else z)
            gain = (self.cov @ self.a) / (sd * sd)
            y = y + np.outer(s - y @ self.a, gain)
        return y[:, 0] if self.dim == 1 else y

    def _logpdf(self, x):
        if not self._inside(float(self.a @ x)):
            return -math.inf
        return self._frozen.logpdf(x) - self._kept


@dataclass(frozen=True, eq=False, repr=False)
class _Dirichlet(Dist):
    alpha: np.ndarray

    @property
    def dim(self):
        return len(self.alpha)

    def draw(self, rng, n):
        return rng.dirichlet(self.alpha, size=n)

    def _logpdf(self, x):
        if np.any(x < 0) or abs(float(np.sum(x)) - 1.0) > 1e-9:
            return -math.inf
        return stats.dirichlet.logpdf(np.clip(x, 1e-300, None) / np.sum(x), self.alpha)


# --- values ----------------------------------------------------------------------------------------


def _as_vector(x, dim: int) -> np.ndarray | None:
    """A value (float, int, tuple, list, numpy array, or a Prolog number/tuple/list term) as a vector."""
    if isinstance(x, Term):
        x = _term_value(x)
        if x is None:
            return None
    if isinstance(x, (bool, np.bool_)):
        return None
    if isinstance(x, (int, float, np.integer, np.floating)):
        vec = np.array([float(x)])
    else:
        try:
            vec = np.asarray(x, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return None
    if len(vec) != dim or not np.all(np.isfinite(vec)):
        return None
    return vec


def _term_value(t: Term):
    if isinstance(t, Number):
        return t.value
    if isinstance(t, Struct) and t.functor == "," and len(t.args) == 2:
        out = []
        while isinstance(t, Struct) and t.functor == "," and len(t.args) == 2:
            out.append(t.args[0])
            t = t.args[1]
        out.append(t)
    elif isinstance(t, Struct) and t.functor == ".":
        out, tail = list_items(t)
        if not (isinstance(tail, Atom) and tail.name == "[]"):
            return None
    else:
        return None
    if not all(isinstance(i, Number) for i in out):
        return None
    return [i.value for i in out]


# --- reading the term ------------------------------------------------------------------------------


class _Reader:
    """Reads a distribution term's arguments under ``deref``, failing at the best-known place."""

    def __init__(self, term: Struct, deref, loc: Location | None):
        self.term = term
        self.deref = deref
        self.name = f"{term.functor}/{len(term.args)}"
        self.loc = loc if loc is not None else NOWHERE
        here = location(term)
        self.here = here if here is not NOWHERE and here.file != NOWHERE.file else self.loc

    def fail(self, message: str, at: Term | None = None):
        where = self.here
        if at is not None:
            loc = location(at)
            if loc is not NOWHERE and loc.file != NOWHERE.file:
                where = loc
        raise GroundingError(f"{self.name}: {message}", where)

    def number(self, t: Term, what: str) -> float:
        d = self.deref(t)
        if isinstance(d, Var):
            self.fail(f"the {what} is unbound ({d.name}): bind it in the clause's body", t)
        if isinstance(d, Number):
            v = d.value
        elif isinstance(d, Struct) and d.functor not in (".", ","):
            try:
                v = evaluate(d, self)
            except GroundingError as exc:
                self.fail(f"the {what} {self.show(d)} is not a number ({exc.message})", t)
        else:
            self.fail(f"the {what} {self.show(d)} is not a number", t)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"the {what} {self.show(d)} is not a number", t)
        try:
            f = float(v)
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            self.fail(f"the {what} {self.show(d)} is not a finite number", t)
        return f

    def numbers(self, t: Term, what: str) -> list[float]:
        """A proper, non-empty list of numbers (HYPE's means and covariances)."""
        d = self.deref(t)
        items, tail = list_items(d, self.deref)
        tail = self.deref(tail)
        if not (isinstance(tail, Atom) and tail.name == "[]"):
            self.fail(f"the {what} {self.show(d)} is not a list of numbers", t)
        if not items:
            self.fail(f"the {what} is an empty list", t)
        if len(items) > MAX_ITEMS:
            self.fail(f"the {what} has {len(items)} items (at most {MAX_ITEMS})", t)
        return [self.number(i, f"{what}'s item") for i in items]

    def tuple_or_list(self, t: Term, what: str) -> list[float]:
        """``(A1,..,An,C)`` or ``[A1,..,An,C]`` (HYPE's test_to_list): a cut's line."""
        d = self.deref(t)
        if isinstance(d, Struct) and d.functor == "," and len(d.args) == 2:
            out = []
            while isinstance(d, Struct) and d.functor == "," and len(d.args) == 2:
                out.append(self.number(d.args[0], what))
                d = self.deref(d.args[1])
            out.append(self.number(d, what))
            return out
        if isinstance(d, Struct) and d.functor == ".":
            return self.numbers(d, what)
        return [self.number(d, what)]

    def pairs(self, t: Term, what: str) -> list[tuple[Term, Term]]:
        """A list of ``(X, Y)`` pairs."""
        d = self.deref(t)
        items, tail = list_items(d, self.deref)
        if not (isinstance(self.deref(tail), Atom) and self.deref(tail).name == "[]"):
            self.fail(f"the {what} {self.show(d)} is not a list of (A, B) pairs", t)
        if not items:
            self.fail(f"the {what} is an empty list", t)
        if len(items) > MAX_ITEMS:
            self.fail(f"the {what} has {len(items)} items (at most {MAX_ITEMS})", t)
        out = []
        for item in items:
            i = self.deref(item)
            if not (isinstance(i, Struct) and i.functor == "," and len(i.args) == 2):
                self.fail(f"expected a pair (A, B) in the {what}, got {self.show(i)}", item)
            out.append((i.args[0], i.args[1]))
        return out

    def show(self, t: Term) -> str:
        text = to_text(_resolve(t, self.deref))
        return text if len(text) <= 60 else text[:40] + f"...({len(text)} characters)"


def _resolve(t: Term, deref, depth: int = 0) -> Term:
    t = deref(t)
    if isinstance(t, Struct) and depth < 50:
        return Struct(t.functor, tuple(_resolve(a, deref, depth + 1) for a in t.args), t.loc)
    return t


def _identity(t: Term) -> Term:
    return t


def make(term: Term, deref=None, loc: Location | None = None) -> Dist:
    """The :class:`Dist` of a continuous distribution term whose arguments ``deref`` resolves.

    ``deref`` is an engine environment's dereference (identity when None);
    ``loc`` the clause's location, used where the term itself has none.
    """
    deref = deref or _identity
    term = deref(term)
    if isinstance(term, Struct) and term.functor == "gaussian" and len(term.args) == 2:
        # the lazy path's hot case: gaussian(Mean, Variance) with numbers (HYPE's random walks)
        m, v = deref(term.args[0]), deref(term.args[1])
        if type(m) is Number and type(v) is Number and type(m.value) in (int, float) and type(v.value) in (int, float):
            mean, var = float(m.value), float(v.value)
            if var > 0 and math.isfinite(mean) and math.isfinite(var):
                dist = _Normal(mean, math.sqrt(var))
                object.__setattr__(dist, "_src", (term, deref))
                return dist
    if not isinstance(term, Struct):
        raise GroundingError(f"{to_text(term)} is not a distribution", loc)
    r = _Reader(term, deref, loc)
    f, args = term.functor, term.args
    if f in _UNSUPPORTED:
        hint = " (DC's normal distribution is gaussian(Mean, Variance))" if f == "normal" else ""
        r.fail("this continuous distribution is not supported" + hint + "; supported: "
               + ", ".join(sorted(SUPPORTED)))
    if f not in SUPPORTED:
        raise GroundingError(f"unknown continuous distribution {r.name}", r.here)
    if len(args) not in SUPPORTED[f]:
        want = " or ".join(f"{f}/{n}" for n in SUPPORTED[f])
        r.fail(f"wrong number of arguments (expected {want})")
    dist = _BUILDERS[f](r, args)
    object.__setattr__(dist, "_src", (term, deref))
    return dist


# --- builders ---------------------------------------------------------------------------------------


def _variance(r: _Reader, t: Term, what="variance") -> float:
    v = r.number(t, what)
    if v < 0:
        r.fail(f"the {what} {_num(v)} is negative (gaussian's second argument is a variance, not a standard"
               " deviation)" if what == "variance" else f"the {what} {_num(v)} is negative", t)
    return v


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(v)


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _positive(r: _Reader, t: Term, what: str) -> float:
    v = r.number(t, what)
    if v <= 0:
        r.fail(f"the {what} {_num(v)} is not positive", t)
    return v


def _gaussian_parts(r: _Reader, m: Term, c: Term):
    """(mean vector, covariance matrix) of gaussian(M, V) or gaussian([M..], [C..]), checked."""
    dm = r.deref(m)
    if isinstance(dm, Struct) and dm.functor == "." or isinstance(dm, Atom) and dm.name == "[]":
        mean = np.array(r.numbers(m, "mean"))
        n = len(mean)
        dc = r.deref(c)
        if not (isinstance(dc, Struct) and dc.functor == "."):
            r.fail(f"the covariance {r.show(dc)} of a mean list must be a list of {n * n} numbers (row-major)", c)
        flat = r.numbers(c, "covariance")
        if len(flat) != n * n:
            r.fail(f"the covariance has {len(flat)} numbers; a mean of {n} needs {n * n} (row-major)", c)
        if n == 1:
            if flat[0] < 0:
                r.fail(f"the variance {_num(flat[0])} is negative (gaussian's covariance holds variances,"
                       " not standard deviations)", c)
            return mean, np.array([flat])
        cov = np.array(flat).reshape(n, n)
        scale = max(1.0, float(np.max(np.abs(cov))))
        if float(np.max(np.abs(cov - cov.T))) > _TOL * scale:
            r.fail("the covariance matrix is not symmetric", c)
        cov = (cov + cov.T) / 2
        try:
            np.linalg.cholesky(cov)        # positive definite: the common case, cheaper than eigenvalues
        except np.linalg.LinAlgError:
            eig = np.linalg.eigvalsh(cov)
            if eig[0] < -1e-9 * scale:
                r.fail(f"the covariance matrix is not positive semi-definite (eigenvalue {eig[0]:.3g})", c)
        return mean, cov
    dc = r.deref(c)
    if isinstance(dc, Struct) and dc.functor == ".":
        r.fail(f"a scalar mean {r.show(dm)} takes a scalar variance, not the list {r.show(dc)}", c)
    return np.array([r.number(m, "mean")]), np.array([[_variance(r, c)]])


def _gaussian_of(mean, cov) -> Dist:
    if not np.any(cov):
        return _Point(tuple(float(v) for v in mean))
    if len(mean) == 1:
        return _Normal(float(mean[0]), math.sqrt(cov[0, 0]))
    return _Gaussian(mean, cov)


def _b_gaussian(r, args):
    return _gaussian_of(*_gaussian_parts(r, args[0], args[1]))


def _b_indep(r, args):
    parts = []
    for m, c in r.pairs(args[0], "list of (Means, Covariance) blocks"):
        parts.append(_gaussian_of(*_gaussian_parts(r, m, c)))
    return parts[0] if len(parts) == 1 else _Product(tuple(parts))


def _uniform(r, a: Term, b: Term) -> Dist:
    lo, hi = r.number(a, "lower bound"), r.number(b, "upper bound")
    if not lo < hi:
        r.fail(f"the range [{_num(lo)}, {_num(hi)}] is empty (the lower bound must be below the upper)", b)
    return _Uniform(lo, hi)


def _b_cont_uniform(r, args):
    if len(args) == 1:
        ranges = r.pairs(args[0], "list of (Low, High) ranges")
    else:
        ranges = [(args[i], args[i + 1]) for i in range(0, len(args), 2)]
    parts = tuple(_uniform(r, a, b) for a, b in ranges)
    return parts[0] if len(parts) == 1 else _Product(parts)


def _b_uniform(r, args):
    return _uniform(r, args[0], args[1])


def _b_beta(r, args):
    a, b = _positive(r, args[0], "first shape"), _positive(r, args[1], "second shape")
    const = special.betaln(a, b)

    def logpdf(v):
        if not 0 <= v <= 1:
            return -math.inf
        return float(special.xlogy(a - 1, v) + special.xlog1py(b - 1, -v) - const)
    return _Univariate(lambda rng, n: rng.beta(a, b, size=n), logpdf)


def _b_gamma(r, args):
    shape, scale = _positive(r, args[0], "shape"), _positive(r, args[1], "scale")
    const = special.gammaln(shape) + shape * math.log(scale)

    def logpdf(v):
        if v < 0:
            return -math.inf
        return float(special.xlogy(shape - 1, v) - v / scale - const)
    return _Univariate(lambda rng, n: rng.gamma(shape, scale, size=n), logpdf)


def _b_invgamma(r, args):
    shape, scale = _positive(r, args[0], "shape"), _positive(r, args[1], "scale")
    const = shape * math.log(scale) - special.gammaln(shape)

    def logpdf(v):
        if v <= 0:
            return -math.inf
        return const - (shape + 1) * math.log(v) - scale / v
    return _Univariate(lambda rng, n: 1.0 / rng.gamma(shape, 1.0 / scale, size=n), logpdf)


def _b_poisson(r, args):
    lam = r.number(args[0], "mean")
    if lam < 0:
        r.fail(f"the mean {_num(lam)} is negative", args[0])
    if lam > 1e15:
        r.fail(f"the mean {_num(lam)} is too large to sample", args[0])

    def logpdf(k):
        if k < 0:
            return -math.inf
        return float(special.xlogy(k, lam) - lam - special.gammaln(k + 1))
    return _Univariate(lambda rng, n: rng.poisson(lam, size=n), logpdf, discrete=True)


def _b_student(r, args):
    nu = _positive(r, args[0], "degrees of freedom")
    mean, sd = 0.0, 1.0
    if len(args) == 3:
        mean = r.number(args[1], "mean")
        sd = math.sqrt(_positive(r, args[2], "variance"))
    const = special.gammaln((nu + 1) / 2) - special.gammaln(nu / 2) - 0.5 * math.log(nu * math.pi) - math.log(sd)

    def logpdf(v):
        z = (v - mean) / sd
        return const - (nu + 1) / 2 * math.log1p(z * z / nu)
    return _Univariate(lambda rng, n: mean + sd * rng.standard_t(nu, size=n), logpdf)


def _b_exponential(r, args):
    rate = _positive(r, args[0], "rate")
    log_rate = math.log(rate)

    def logpdf(v):
        return log_rate - rate * v if v >= 0 else -math.inf
    return _Univariate(lambda rng, n: rng.exponential(1.0 / rate, size=n), logpdf)


def _b_dirichlet(r, args):
    alpha = r.numbers(args[0], "concentration list")
    for a in alpha:
        if a <= 0:
            r.fail(f"the concentration {_num(a)} is not positive", args[0])
    if len(alpha) < 2:
        r.fail("a Dirichlet needs at least two concentrations", args[0])
    return _Dirichlet(np.array(alpha))


def _cut(r, m: Term, c: Term, limit: Term, low: bool) -> Dist:
    mean, cov = _gaussian_parts(r, m, c)
    scalar = not (isinstance(r.deref(m), Struct) and r.deref(m).functor == ".")
    if scalar:
        lim = r.number(limit, "limit")
        sd = math.sqrt(cov[0, 0])
        if sd == 0:
            return _Point((max(mean[0], lim) if low else min(mean[0], lim),))
        return _Censored(float(mean[0]), sd, lim, low)
    line = r.tuple_or_list(limit, "cut line")
    if len(line) != len(mean) + 1:
        r.fail(f"the cut line has {len(line)} numbers; a mean of {len(mean)} needs {len(mean) + 1}"
               " (coefficients A1..An, then the bound C of A.x " + (">=" if low else "=<") + " C)", limit)
    a, bound = np.array(line[:-1]), line[-1]
    if not np.any(a):
        r.fail("the cut line's coefficients are all zero", limit)
    dist = _LinearCut(mean, cov, a, float(bound), low)
    if dist._log_kept() < math.log(1e-300) or dist._log_kept() == -math.inf:
        r.fail("the cut keeps no probability mass (the Gaussian lies entirely on the cut side)", limit)
    return dist


def _b_cutmin(r, args):
    return _cut(r, args[0], args[1], args[2], True)


def _b_cutmax(r, args):
    return _cut(r, args[0], args[1], args[2], False)


def _indep_cut(r, args, low: bool):
    blocks = r.pairs(args[0], "list of (Means, Covariance) blocks")
    d = r.deref(args[1])
    limits, tail = list_items(d, r.deref)
    if not (isinstance(r.deref(tail), Atom) and r.deref(tail).name == "[]"):
        r.fail(f"the limits {r.show(d)} are not a list", args[1])
    if len(limits) != len(blocks):
        r.fail(f"{_count(len(blocks), 'block')} but {_count(len(limits), 'limit')} (one limit per block)", args[1])
    parts = tuple(_cut(r, m, c, lim, low) for (m, c), lim in zip(blocks, limits))
    return parts[0] if len(parts) == 1 else _Product(parts)


_BUILDERS = {
    "gaussian": _b_gaussian,
    "indepGaussians": _b_indep,
    "contUniform": _b_cont_uniform,
    "uniform": _b_uniform,
    "beta": _b_beta,
    "gamma": _b_gamma,
    "invgamma": _b_invgamma,
    "poisson": _b_poisson,
    "student": _b_student,
    "exponential": _b_exponential,
    "dirichlet": _b_dirichlet,
    "gaussian_cutmin": _b_cutmin,
    "gaussian_cutmax": _b_cutmax,
    "indepGaussians_cutmin": lambda r, a: _indep_cut(r, a, True),
    "indepGaussians_cutmax": lambda r, a: _indep_cut(r, a, False),
}
