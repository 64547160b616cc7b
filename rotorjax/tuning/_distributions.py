"""The distributions of uncertain parameters and the risk measures of robust tuning
(:mod:`rotorjax.tuning._robust`), parsed in one place, in a module without JAX (``rotorjax tune``
parses ``--uncertain`` and ``--risk`` with it before JAX starts)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

KINDS = {"U": "uniform on [a, b]", "N": "normal, mean a, standard deviation b",
         "LogU": "log-uniform on [a, b] (0 < a < b)"}
"""The distribution kinds of :class:`Distribution` and what ``a``, ``b`` mean."""

_SPEC = re.compile(r"^\s*(U|N|LogU)\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)\s*$")


@dataclass(frozen=True)
class Distribution:
    """One uncertain parameter's distribution: ``U(a, b)`` (uniform, a < b), ``N(a, b)`` (normal with
    mean a and standard deviation b > 0) or ``LogU(a, b)`` (log-uniform, 0 < a < b); a, b in the
    parameter's own units."""

    kind: str
    a: float
    b: float

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown distribution {self.kind!r}; known: U(a,b), N(mu,sigma), LogU(a,b)")
        a, b = self.a, self.b
        if not (isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{self}: a and b must be finite numbers")
        if self.kind == "U" and not a < b:
            raise ValueError(f"{self}: needs a < b")
        if self.kind == "N" and not b > 0:
            raise ValueError(f"{self}: needs sigma > 0")
        if self.kind == "LogU" and not 0 < a < b:
            raise ValueError(f"{self}: needs 0 < a < b")

    def __str__(self):
        return f"{self.kind}({self.a:g},{self.b:g})"

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n,) draws from ``rng`` (numpy's Generator)."""
        if self.kind == "U":
            return rng.uniform(self.a, self.b, n)
        if self.kind == "N":
            return rng.normal(self.a, self.b, n)
        return np.exp(rng.uniform(math.log(self.a), math.log(self.b), n))

    @property
    def nominal(self) -> float:
        """The centre the nominal design uses: the mean (U, N) or the geometric mean (LogU)."""
        return math.sqrt(self.a * self.b) if self.kind == "LogU" else (self.a if self.kind == "N" else (self.a + self.b) / 2)


def parse_distribution(text: str) -> Distribution:
    """``"U(40,80)"``, ``"N(60,5)"``, ``"LogU(1e-3,1e-1)"`` -> :class:`Distribution`; ``ValueError`` with
    one line for anything else."""
    m = _SPEC.match(str(text))
    if not m:
        raise ValueError(f"distribution must be U(a,b), N(mu,sigma) or LogU(a,b), got {text!r}")
    try:
        a, b = float(m.group(2)), float(m.group(3))
    except ValueError:
        raise ValueError(f"distribution {text!r}: a and b must be numbers") from None
    return Distribution(m.group(1), a, b)


@dataclass(frozen=True)
class Risk:
    """How the per-sample losses are reduced (module docstring): ``kind`` "mean", "worst" or "cvar"
    (then ``alpha`` in [0, 1): the mean of the worst 1 - alpha fraction)."""

    kind: str = "mean"
    alpha: float | None = None

    def __post_init__(self):
        if self.kind not in ("mean", "worst", "cvar"):
            raise ValueError(f"risk must be mean, worst or cvar[:ALPHA], got {self.kind!r}")
        if self.kind == "cvar":
            a = self.alpha
            if not (isinstance(a, (int, float)) and not isinstance(a, bool) and 0 <= a < 1):
                raise ValueError(f"cvar: ALPHA must be a number in [0, 1), got {a!r}")
        elif self.alpha is not None:
            raise ValueError(f"risk {self.kind} takes no ALPHA")

    def __str__(self):
        return f"cvar:{self.alpha:g}" if self.kind == "cvar" else self.kind

    def reduce(self, losses):
        """The risk of the (S,) losses: a scalar, differentiable (module docstring)."""
        import jax.numpy as jnp

        losses = jnp.asarray(losses)
        if self.kind == "mean":
            return jnp.mean(losses)
        if self.kind == "worst":
            return jnp.max(losses)
        n = losses.shape[0]
        m = (1.0 - self.alpha) * n
        k = math.floor(m)
        worst_first = -jnp.sort(-losses)
        # weights: 1 for the floor(m) worst, (m - floor(m)) for the next, 0 after; sum = m
        w = np.zeros(n)
        w[:min(k, n)] = 1.0
        if k < n:
            w[k] = m - k
        return jnp.sum(jnp.asarray(w) * worst_first) / m


def parse_risk(text: str) -> Risk:
    """``"mean"``, ``"worst"``, ``"cvar"`` (alpha 0.9) or ``"cvar:0.8"`` -> :class:`Risk`."""
    kind, sep, alpha = str(text).strip().partition(":")
    if kind == "cvar":
        if not sep:
            return Risk("cvar", 0.9)
        try:
            a = float(alpha)
        except ValueError:
            raise ValueError(f"--risk cvar:ALPHA: ALPHA must be a number in [0, 1), got {alpha!r}") from None
        return Risk("cvar", a)
    if sep:
        raise ValueError(f"risk {kind} takes no ALPHA, got {text!r}")
    return Risk(kind)


def draw_samples(uncertain: dict, n: int, seed: int) -> np.ndarray:
    """(n, P) samples of the P uncertain parameters (``uncertain``: {name: :class:`Distribution`}, in
    its order), from ``numpy.random.default_rng(seed)``; reproducible for one (uncertain, n, seed)."""
    if isinstance(n, bool) or int(n) != n or int(n) < 1:
        raise ValueError(f"the number of samples must be an integer >= 1, got {n!r}")
    rng = np.random.default_rng(int(seed))
    return np.stack([d.sample(rng, int(n)) for d in uncertain.values()], axis=1)
