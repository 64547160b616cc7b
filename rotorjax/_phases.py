"""Sines and cosines of phases linear in time, advanced by exact rotations in fixed-step runs.

The loops' nonlinear parts evaluate ``sin`` and ``cos`` of phases linear in ``t``: phi_d's
``w_k t`` (Eq. 5.19), the imbalance forcing's ``w t + phase`` (Eq. 5.5). A fixed-step run
needs them at ``t = t_b + d`` for the steps of a bin that starts at ``t_b`` and for the
stages' offsets, ``d = n h + o``. With ``theta(t) = a t + b``,

    sin(theta(t_b + d)) = sin(theta(t_b)) cos(a d) + cos(theta(t_b)) sin(a d),
    cos(theta(t_b + d)) = cos(theta(t_b)) cos(a d) - sin(theta(t_b)) sin(a d),

so one sine and cosine per phase and bin, and a table of ``cos(a d)``, ``sin(a d)`` per run,
give every stage's value with two products and a sum: angle addition, exact up to round-off
(no recurrence; nothing accumulates over the run). It matters for speed: XLA:CPU evaluates a
float64 sine or cosine as a scalar library call (~8 ns, the time of ~30 vector multiply-adds,
measured on the 2-core CPU of the benchmarks), and the thesis loops evaluate 12 (Jeffcott) to
~150 (shaft, nd = 71) of them per step.

:class:`Phases` finds these phases in the function's jaxpr, without any help from the plant
or the controller: it traces ``fn(t, *args)`` once, marks the values that depend on ``t`` but
not on ``args``, follows which of them are affine in ``t`` (``t`` itself; sums and differences
of affine values and ``t``-free ones; products with, and quotients by, ``t``-free values;
reshapes, slices, transposes, concatenations and float conversions of affine values), and
takes every ``sin`` or ``cos`` of an affine value as a phase. Everything else, a ``t >= t_on``
switch included, is evaluated as written, at the stage's own time.
"""

from __future__ import annotations

import jax
import jax.extend.core.primitives as prim
import jax.numpy as jnp
from jax import lax
from jax.extend.core import Literal

_STRUCTURAL = {prim.broadcast_in_dim_p, prim.reshape_p, prim.squeeze_p, prim.transpose_p, prim.slice_p,
               prim.concatenate_p, prim.copy_p, prim.neg_p, prim.add_p, prim.sub_p}
_STACK = getattr(lax, "stack_p", None)
if _STACK is not None:
    _STRUCTURAL.add(_STACK)
_CONST, _TIME, _STATE = 0, 1, 2


def _read(env, v):
    return v.val if isinstance(v, Literal) else env[v]


def _bind(eqn, invals):
    out = eqn.primitive.bind(*invals, **eqn.primitive.get_bind_params(eqn.params))
    return out if eqn.primitive.multiple_results else [out]


def _affine(eqn, kinds, affine) -> bool:
    """Whether the ``t``-dependent equation ``eqn`` maps affine values to affine values."""
    p = eqn.primitive
    timed = [v for v, k in zip(eqn.invars, kinds) if k == _TIME]
    if not all(v in affine for v in timed):
        return False
    if p in _STRUCTURAL:
        return True
    if p is prim.convert_element_type_p:
        return bool(jnp.issubdtype(eqn.params["new_dtype"], jnp.floating))
    if p is prim.mul_p:
        return len(timed) == 1
    if p is prim.div_p:
        return kinds[0] == _TIME and kinds[1] == _CONST
    return False


class Phases:
    """The phases linear in ``t`` of ``fn(t, *args)`` (module docstring).

    Build it inside the traced computation that evaluates it: values that ``fn`` closes over
    become constants of its trace. ``t``: a scalar like the times ``fn`` will be given;
    ``args``: example arguments (pytrees of arrays; only their shapes and dtypes matter).
    """

    def __init__(self, fn, t, *args):
        closed, out_shape = jax.make_jaxpr(fn, return_shape=True)(t, *args)
        self._jaxpr, self._consts = closed.jaxpr, closed.consts
        self._out_tree = jax.tree.structure(out_shape)
        jaxpr = self._jaxpr
        kind = {v: _CONST for v in jaxpr.constvars}
        kind[jaxpr.invars[0]] = _TIME
        kind.update({v: _STATE for v in jaxpr.invars[1:]})
        affine = {jaxpr.invars[0]}
        self._groups = []  # the phases' argument variables
        self._site = {}  # equation index -> phase index, for its sin / cos
        for i, eqn in enumerate(jaxpr.eqns):
            kinds = [_CONST if isinstance(v, Literal) else kind[v] for v in eqn.invars]
            k = max(kinds, default=_CONST)
            kind.update((o, k) for o in eqn.outvars)
            if k != _TIME:
                continue
            if _affine(eqn, kinds, affine):
                affine.update(eqn.outvars)
            elif eqn.primitive in (prim.sin_p, prim.cos_p) and eqn.invars[0] in affine:
                arg = eqn.invars[0]
                if arg not in self._groups:
                    self._groups.append(arg)
                self._site[i] = self._groups.index(arg)
        self._kind = kind

    @property
    def count(self) -> int:
        """The number of phases found."""
        return len(self._groups)

    def phases(self, t) -> list:
        """``theta_g(t)`` of every phase ``g`` (arrays, rad), computed as ``fn`` computes them."""
        env = dict(zip(self._jaxpr.constvars, self._consts))
        env[self._jaxpr.invars[0]] = t
        missing = set(self._groups)
        for eqn in self._jaxpr.eqns:
            if not missing:
                break
            if not eqn.outvars or self._kind[eqn.outvars[0]] == _STATE:
                continue
            outs = _bind(eqn, [_read(env, v) for v in eqn.invars])
            env.update(zip(eqn.outvars, outs))
            missing.difference_update(eqn.outvars)
        return [env[g] for g in self._groups]

    def slopes(self, t) -> list:
        """``a_g = d theta_g / dt`` of every phase, rad/s (the same at every ``t``)."""
        t = jnp.asarray(t)
        return list(jax.jvp(self.phases, (t,), (jnp.ones_like(t),))[1])

    def __call__(self, t, args, trig):
        """``fn(t, *args)``, the sine and cosine of phase ``g`` taken from ``trig(g) -> (sin, cos)``
        (its values at this ``t``); every other value computed as ``fn`` computes it."""
        env = dict(zip(self._jaxpr.constvars, self._consts))
        env.update(zip(self._jaxpr.invars, jax.tree.leaves((t, *args))))
        given = {}
        for i, eqn in enumerate(self._jaxpr.eqns):
            g = self._site.get(i)
            if g is None:
                outs = _bind(eqn, [_read(env, v) for v in eqn.invars])
            else:
                if g not in given:
                    given[g] = trig(g)
                outs = [given[g][0] if eqn.primitive is prim.sin_p else given[g][1]]
            env.update(zip(eqn.outvars, outs))
        return jax.tree.unflatten(self._out_tree, [_read(env, v) for v in self._jaxpr.outvars])
