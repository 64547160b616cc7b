"""The fixed-step loop of a batch of runs with every per-run number a row over the runs.

Why
---
A sweep advances thousands of runs of a small loop (4 to 20 plant states, a few controller
gains) under ``jax.vmap``. There every per-run array gets the batch as a leading axis, and
XLA:CPU compiles each small operation of the step (a 2 x 3 gain times a 3-vector, a 4 x 4
propagator times a state) into its own loop over the batch with inner trip counts of 2, 3 or
4: about 75 such loops per ETDRK4 step of the Jeffcott ADR loop, ~200 ns per run and step.

:func:`scan` runs the same loop with every per-run *number* held as its own array over the
runs (shape ``(batch,)``, a "row"): the step's jaxpr is interpreted equation by equation on
numpy object arrays of rows, so that reshapes, slices, transposes, broadcasts and
concatenations only rearrange rows (no computation), a matrix product is a sum of row
products, a reduction a chain of row operations, and everything the step computes is an
elementwise operation on rows of one shape. Under XLA:CPU's multi-output fusion
(:func:`enabled`, set by :func:`rotorjax.sweep.use_cpu_cores`) XLA then fuses the whole step
into a few loops over the runs, each vectorised across them.

Nothing is approximated. Per run the operations are those of the jaxpr; the only difference
is the order of the terms of a matrix product's sums (here left to right over the
contracted index), so the numbers agree with the ``vmap`` loop's to rounding (tests).

Where it is not used
--------------------
Outside ``vmap`` (one run) and for derivatives (``custom_jvp``: tangents take the plain
``lax.scan``); where XLA:CPU's multi-output fusion is off (without it XLA duplicates shared
row computations into every consumer: measured 6x slower than the ``vmap`` loop); and for a
step of more than :data:`MAX_ELEMENT_OPS` per-run element operations (the 20-state shaft,
whose 20 x 20 propagators would compile to tens of thousands of row operations: measured at
nd = 3, 8,114 element operations, 215 s of compilation and 1.3x the ``vmap`` loop's run time);
and for a step with a per-run operation that has no row rule here (a gather, a factorisation),
which runs as the ``vmap`` loop. Triangular solves have a rule (substitution row by row: the
hub observer's LU solve).
"""

from __future__ import annotations

import functools
import operator
import os

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Literal

MAX_ELEMENT_OPS = 6000
"""Largest per-run count of element operations of a step that :func:`scan` evaluates as rows
(more: the ``vmap`` loop)."""

MULTI_OUTPUT_OPTION = "xla_cpu_use_multi_output_fusion=true"
"""The XLA:CPU backend option (in ``--xla_backend_extra_options`` of ``XLA_FLAGS``) under which
the row evaluation pays (module docstring)."""

_ELEMENTWISE = frozenset("""
add sub mul div neg max min pow integer_pow sin cos tan asin acos atan atan2 sinh cosh tanh exp
exp2 log log1p expm1 sqrt rsqrt cbrt abs sign floor ceil round is_finite eq ne lt le gt ge and
or not xor select_n convert_element_type nextafter logistic erf erfc square rem clamp copy
copy_p reduce_precision shift_left shift_right_logical shift_right_arithmetic population_count
""".split())
_REDUCERS = {
    "reduce_sum": operator.add, "reduce_max": jax.lax.max, "reduce_min": jax.lax.min,
    "reduce_and": jax.lax.bitwise_and, "reduce_or": jax.lax.bitwise_or, "reduce_prod": operator.mul,
}
_CALLS = {"pjit": "jaxpr", "jit": "jaxpr", "closed_call": "call_jaxpr", "core_call": "call_jaxpr",
          "custom_jvp_call": "call_jaxpr", "custom_vjp_call": "call_jaxpr",
          "custom_vjp_call_jaxpr": "fun_jaxpr", "remat": "jaxpr", "checkpoint": "jaxpr"}


def enabled() -> bool:
    """Whether :func:`scan` evaluates batches as rows in this process: XLA:CPU with
    :data:`MULTI_OUTPUT_OPTION` in ``XLA_FLAGS`` (read when JAX starts)."""
    return MULTI_OUTPUT_OPTION in os.environ.get("XLA_FLAGS", "") and jax.default_backend() == "cpu"


class _Rows:
    """A per-run value of shape ``rows.shape``: an object array whose entries are arrays of shape
    ``(size,)`` over the runs (``batched``), or a plain array the same for every run."""

    __slots__ = ("rows", "batched")

    def __init__(self, rows, batched: bool):
        self.rows, self.batched = rows, batched


def _object(shape) -> np.ndarray:
    return np.empty(tuple(shape), dtype=object)


def _pack(rows, shape) -> np.ndarray:
    """A list of rows as an object array of ``shape`` (C order)."""
    out = _object(shape)
    for idx, r in zip(np.ndindex(*out.shape), rows):
        out[idx] = r
    return out


class _Interpreter:
    """Evaluates a per-run jaxpr on :class:`_Rows` values over ``size`` runs."""

    def __init__(self, size: int):
        self.size = size

    def rows_of(self, v: _Rows, shape, dtype) -> np.ndarray:
        """``v`` broadcast to the per-run ``shape`` as an object array of ``(size,)`` rows."""
        if v.batched:
            r = v.rows
            if r.shape != tuple(shape):
                r = np.broadcast_to(r.reshape((1,) * (len(shape) - r.ndim) + r.shape), tuple(shape))
            if r.size and r.flat[0].dtype != dtype:  # the rows of one value share its dtype
                out = _object(r.shape)
                for idx in np.ndindex(*r.shape):
                    out[idx] = r[idx].astype(dtype)
                return out
            return r
        a = jnp.broadcast_to(jnp.asarray(v.rows, dtype), tuple(shape))
        out = _object(shape)
        for idx in np.ndindex(*shape):
            out[idx] = jnp.broadcast_to(a[idx], (self.size,))
        return out

    def run(self, jaxpr, consts, args):
        env = {}

        def read(v):
            if isinstance(v, Literal):
                return _Rows(np.asarray(v.val, dtype=v.aval.dtype), False)
            return env[v]

        env.update(zip(jaxpr.constvars, consts))
        env.update(zip(jaxpr.invars, args))
        for eqn in jaxpr.eqns:
            ins = [read(v) for v in eqn.invars]
            if not any(x.batched for x in ins):
                outs = eqn.primitive.bind(*[x.rows for x in ins], **eqn.primitive.get_bind_params(eqn.params))
                outs = [_Rows(o, False) for o in (outs if eqn.primitive.multiple_results else [outs])]
            else:
                outs = self.eqn(eqn, ins)
                if not eqn.primitive.multiple_results:
                    outs = [outs]
            env.update(zip(eqn.outvars, outs))
        return [read(v) for v in jaxpr.outvars]

    def eqn(self, eqn, ins):
        name, p = eqn.primitive.name, eqn.params
        out_aval = eqn.outvars[0].aval
        if name in _ELEMENTWISE and not eqn.primitive.multiple_results:
            shape = out_aval.shape
            args = [self.rows_of(x, shape, v.aval.dtype) for x, v in zip(ins, eqn.invars)]
            out = _object(shape)
            for idx in np.ndindex(*shape):
                out[idx] = eqn.primitive.bind(*[a[idx] for a in args], **p)
            return _Rows(out, True)
        if name in _CALLS and _CALLS[name] in p:
            inner = p[_CALLS[name]]
            if hasattr(inner, "jaxpr"):  # a ClosedJaxpr
                outs = self.run(inner.jaxpr, [_Rows(c, False) for c in inner.consts], ins)
            else:
                outs = self.run(inner, [], ins)
            return outs if eqn.primitive.multiple_results else outs[0]
        if name == "broadcast_in_dim" and len(ins) == 1:
            shape, dims = tuple(p["shape"]), tuple(p["broadcast_dimensions"])
            r = ins[0].rows
            expanded = r.reshape([r.shape[dims.index(d)] if d in dims else 1 for d in range(len(shape))])
            return _Rows(np.broadcast_to(expanded, shape), True)
        if name == "reshape" and p.get("dimensions") is None:
            return _Rows(ins[0].rows.reshape(tuple(p["new_sizes"])), True)
        if name == "squeeze":
            return _Rows(np.squeeze(ins[0].rows, axis=tuple(p["dimensions"])), True)
        if name == "expand_dims":
            return _Rows(np.expand_dims(ins[0].rows, tuple(p["dimensions"])), True)
        if name == "transpose":
            return _Rows(np.transpose(ins[0].rows, tuple(p["permutation"])), True)
        if name == "slice":
            strides = p["strides"] or (1,) * len(p["start_indices"])
            index = tuple(slice(s, e, st) for s, e, st in zip(p["start_indices"], p["limit_indices"], strides))
            return _Rows(ins[0].rows[index], True)
        if name == "rev":
            index = tuple(slice(None, None, -1) if d in p["dimensions"] else slice(None)
                          for d in range(ins[0].rows.ndim))
            return _Rows(ins[0].rows[index], True)
        if name == "concatenate":
            parts = [self.rows_of(x, v.aval.shape, out_aval.dtype) for x, v in zip(ins, eqn.invars)]
            return _Rows(np.concatenate(parts, axis=p["dimension"]), True)
        if name == "stack":
            parts = [self.rows_of(x, v.aval.shape, out_aval.dtype) for x, v in zip(ins, eqn.invars)]
            return _Rows(np.stack(parts, axis=p["axis"]), True)
        if name == "split":
            cuts = np.cumsum(p["sizes"])[:-1]
            return [_Rows(r, True) for r in np.split(ins[0].rows, cuts, axis=p["axis"])]
        if name == "dot_general":
            return self.dot_general(eqn, ins)
        if name == "triangular_solve" and p["left_side"] and not p["conjugate_a"]:
            return self.triangular_solve(eqn, ins)
        if name in _REDUCERS:
            return self.reduce(eqn, ins, _REDUCERS[name])
        return self.fallback(eqn, ins)

    def dot_general(self, eqn, ins):
        """The contraction as sums of row products, left to right over the contracted index."""
        (lc, rc), (lb, rb) = eqn.params["dimension_numbers"]
        lv, rv = eqn.invars
        dtype = eqn.outvars[0].aval.dtype
        x = self.rows_of(ins[0], lv.aval.shape, dtype)
        y = self.rows_of(ins[1], rv.aval.shape, dtype)
        lf = [d for d in range(x.ndim) if d not in lc and d not in lb]
        rf = [d for d in range(y.ndim) if d not in rc and d not in rb]
        x = np.transpose(x, list(lb) + lf + list(lc))
        y = np.transpose(y, list(rb) + rf + list(rc))
        bshape = x.shape[:len(lb)]
        lfs, rfs = x.shape[len(lb):len(lb) + len(lf)], y.shape[len(rb):len(rb) + len(rf)]
        nb, nl, nr = int(np.prod(bshape)), int(np.prod(lfs)), int(np.prod(rfs))
        nc = int(np.prod(x.shape[len(lb) + len(lf):]))
        x = x.reshape(nb, nl, nc)
        y = y.reshape(nb, nr, nc)
        out = _object((nb, nl, nr))
        for b in range(nb):
            for i in range(nl):
                for j in range(nr):
                    if nc == 0:
                        out[b, i, j] = jnp.zeros((self.size,), dtype)
                    else:
                        out[b, i, j] = functools.reduce(operator.add, [x[b, i, k] * y[b, j, k] for k in range(nc)])
        return _Rows(out.reshape(tuple(bshape) + tuple(lfs) + tuple(rfs)), True)

    def triangular_solve(self, eqn, ins):
        """``op(a) x = b`` by substitution, row by row (``op(a)`` = ``a`` or ``a^T``; ``b`` (n, k))."""
        p, dtype = eqn.params, eqn.outvars[0].aval.dtype
        a = self.rows_of(ins[0], eqn.invars[0].aval.shape, dtype)
        b = self.rows_of(ins[1], eqn.invars[1].aval.shape, dtype)
        if a.ndim != 2 or b.ndim != 2:
            return self.fallback(eqn, ins)
        lower = p["lower"]
        if p["transpose_a"]:
            a, lower = a.T, not lower
        n, k = b.shape
        x = _object((n, k))
        for i in (range(n) if lower else range(n - 1, -1, -1)):
            known = range(i) if lower else range(i + 1, n)
            for c in range(k):
                acc = b[i, c]
                for j in known:
                    acc = acc - a[i, j] * x[j, c]
                x[i, c] = acc if p["unit_diagonal"] else acc / a[i, i]
        return _Rows(x, True)

    def reduce(self, eqn, ins, op):
        """A reduction as a chain of row operations over the reduced axes."""
        axes = tuple(eqn.params["axes"])
        r = ins[0].rows
        keep = [d for d in range(r.ndim) if d not in axes]
        r = np.transpose(r, list(axes) + keep)
        n = int(np.prod(r.shape[:len(axes)]))
        if n == 0:
            return self.fallback(eqn, ins)
        r = r.reshape((n,) + r.shape[len(axes):])
        out = _object(r.shape[1:])
        for idx in np.ndindex(*out.shape):
            out[idx] = functools.reduce(op, [r[(k,) + idx] for k in range(n)])
        return _Rows(out, True)

    def split_rows(self, a) -> np.ndarray:
        """An array ``(size, *shape)`` as an object array of rows."""
        out = _object(a.shape[1:])
        flat = a.reshape(self.size, -1)
        for i, idx in enumerate(np.ndindex(*out.shape)):
            out[idx] = flat[:, i]
        return out

    def fallback(self, eqn, ins):
        """An operation without a row rule on per-run values: the batch is left to ``jax.vmap``."""
        raise _NoRule(eqn.primitive.name)


class _NoRule(Exception):
    """A per-run operation of the step has no row rule (:meth:`_Interpreter.fallback`)."""


def _element_ops(jaxpr) -> int:
    """Per-run element operations of ``jaxpr`` (products count their contraction)."""
    total = 0
    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name in _CALLS and _CALLS[name] in eqn.params:
            inner = eqn.params[_CALLS[name]]
            total += _element_ops(inner.jaxpr if hasattr(inner, "jaxpr") else inner)
            continue
        size = sum(int(np.prod(v.aval.shape)) for v in eqn.outvars if hasattr(v.aval, "shape"))
        if name == "dot_general":
            (lc, _), _ = eqn.params["dimension_numbers"]
            shape = eqn.invars[0].aval.shape
            size *= int(np.prod([shape[d] for d in lc]))
        total += max(size, 1)
    return total


def scan(body, init, xs, length: int):
    """``jax.lax.scan(body, init, xs, length=length)`` of one run; as rows under ``jax.vmap``
    where :func:`enabled` (module docstring).

    ``body(carry, x) -> (carry, y)`` as for ``lax.scan`` (it may close over per-run values);
    ``init``, ``xs`` pytrees of arrays (``xs`` with a leading axis ``length``). Returns
    ``(carry, ys)`` as ``lax.scan`` does, with the same values up to rounding.
    """
    if not enabled():
        return jax.lax.scan(body, init, xs, length=length)
    init_leaves, init_tree = jax.tree.flatten(init)
    xs_leaves, xs_tree = jax.tree.flatten(xs)
    nc = len(init_leaves)
    y_tree = []

    def flat_body(*args):
        c1, y = body(init_tree.unflatten(args[:nc]), xs_tree.unflatten(args[nc:]))
        y_leaves, tree = jax.tree.flatten(y)
        y_tree.append(tree)
        return list(init_tree.flatten_up_to(c1)) + list(y_leaves)

    avals = [jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a)) for a in init_leaves]
    avals += [jax.ShapeDtypeStruct(jnp.shape(a)[1:], jnp.result_type(a)) for a in xs_leaves]
    closed = jax.make_jaxpr(flat_body)(*avals)
    jaxpr, consts = closed.jaxpr, list(closed.consts)
    carry_avals = [v.aval for v in jaxpr.invars[:nc]]
    y_avals = [v.aval for v in jaxpr.outvars[nc:]]

    def plain(consts, init_leaves, xs_leaves):
        def f(c, x):
            out = jax.core.eval_jaxpr(jaxpr, consts, *c, *x)
            return list(out[:nc]), list(out[nc:])

        return jax.lax.scan(f, list(init_leaves), list(xs_leaves), length=length)

    if _element_ops(jaxpr) > MAX_ELEMENT_OPS:  # the body as traced above, not traced again
        carry, ys = plain(consts, init_leaves, xs_leaves)
        return init_tree.unflatten(carry), y_tree[0].unflatten(ys)

    def as_rows(size, batched, consts, init_leaves, xs_leaves):
        interp = _Interpreter(size)
        cb, ib, xb = batched
        consts_r = [_Rows(interp.split_rows(c), True) if b else _Rows(c, False) for c, b in zip(consts, cb)]
        # every carried value batched (a carry that starts shared need not stay so), as a flat
        # list of rows; each batched scanned input as rows (length, size)
        init_rows = [interp.split_rows(a) if b else interp.rows_of(_Rows(a, False), av.shape, av.dtype)
                     for a, b, av in zip(init_leaves, ib, carry_avals)]
        shapes = [r.shape for r in init_rows]
        xs_in = []
        for a, b in zip(xs_leaves, xb):
            if b:  # (size, length, *shape) -> rows (length, size)
                flat = jnp.moveaxis(a, 0, -1).reshape(length, -1, size)
                xs_in.append([flat[:, i] for i in range(flat.shape[1])])
            else:
                xs_in.append(a)

        def f(carry, x):
            args, k = [], 0
            for shape in shapes:
                n = int(np.prod(shape))
                args.append(_Rows(_pack(carry[k:k + n], shape), True))
                k += n
            for a, b, leaf in zip(x, xb, xs_leaves):
                if b:
                    args.append(_Rows(_pack(a, leaf.shape[2:]), True))
                else:
                    args.append(_Rows(a, False))
            outs = interp.run(jaxpr, consts_r, args)
            c1 = [r for o, av in zip(outs[:nc], carry_avals) for r in interp.rows_of(o, av.shape, av.dtype).reshape(-1)]
            ys = [list(interp.rows_of(o, av.shape, av.dtype).reshape(-1)) for o, av in zip(outs[nc:], y_avals)]
            return c1, ys

        c_rows, ys_rows = jax.lax.scan(f, [r for rows in init_rows for r in rows.reshape(-1)], xs_in, length=length)
        carry, k = [], 0
        for shape, av in zip(shapes, carry_avals):
            n = int(np.prod(shape))
            part = c_rows[k:k + n]
            k += n
            carry.append(jnp.stack(part, axis=-1).reshape((size,) + tuple(shape)) if n else
                         jnp.zeros((size,) + tuple(shape), av.dtype))
        ys = []
        for rows, av in zip(ys_rows, y_avals):
            if rows:  # each (length, size)
                ys.append(jnp.moveaxis(jnp.stack(rows, axis=-1), 1, 0).reshape((size, length) + tuple(av.shape)))
            else:
                ys.append(jnp.zeros((size, length) + tuple(av.shape), av.dtype))
        return carry, ys

    minor = jax.custom_batching.custom_vmap(plain)

    @minor.def_vmap
    def _rule(size, batched, consts, init_leaves, xs_leaves):
        try:
            out = as_rows(size, batched, consts, init_leaves, xs_leaves)
        except _NoRule:  # e.g. a linear solve in the step: the whole batch under vmap
            axes = jax.tree.map(lambda b: 0 if b else None, batched)
            out = jax.vmap(plain, in_axes=tuple(axes), axis_size=size)(consts, init_leaves, xs_leaves)
        return out, jax.tree.map(lambda _: True, out)

    @jax.custom_jvp
    def fused(consts, init_leaves, xs_leaves):
        return minor(consts, init_leaves, xs_leaves)

    @fused.defjvp
    def _jvp(primals, tangents):
        return jax.jvp(plain, primals, tangents)

    carry, ys = fused(consts, init_leaves, xs_leaves)
    return init_tree.unflatten(carry), y_tree[0].unflatten(ys)
