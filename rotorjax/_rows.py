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

Numbers known at trace time
---------------------------
A row may also be a number known when the program is traced: a constant of the step, a
loop parameter that :func:`rotorjax.sweep` compiled in as a constant (``sweep._Constants``:
every parameter but the grid's, for loops of up to ``sweep.FOLD_MAX_NUMBERS`` numbers), or a
value the integrator computes from such numbers alone (:func:`known`, by numpy: the ETDRK4
loop's input matrix ``B`` and the controller's start). Such rows are folded: ``0 x = 0``,
``1 x = x``, ``x + 0 = x``, ``x - 0 = x``, a select on a known predicate or between one value,
logical operations with a known boolean operand, and any operation on known numbers is
computed once. A carry that keeps its known start (the zero gains of a law
switched off) is found from the loop's jaxpr (:func:`_fixed_carries`; the bins' loop of
:func:`rotorjax.etd.run` likewise, :func:`scan_fixed`) and is a constant of the loop, not
carried. A weight switched off (``dH = 0``), a zero imbalance, the zero entries of an output
matrix or of the input matrix ``B`` then cost nothing per run (for the Jeffcott ADR step of
fig6.3, about 30 % of its row operations; docs/benchmarks.md). ``0 x = 0`` is the one fold
that is not IEEE arithmetic: it is ``NaN`` for ``x = inf`` or ``NaN``. A run whose state is not
finite is still reported as such (the step's check reads the state itself, not a product of it
with a zero).

Where it is not used
--------------------
Outside ``vmap`` (one run) and for derivatives (``custom_jvp``: tangents take the plain
``lax.scan``); where XLA:CPU's multi-output fusion is off (without it XLA duplicates shared
row computations into every consumer, and the rows run several times slower than the ``vmap``
loop); and for a step of more than :data:`MAX_ELEMENT_OPS` per-run element operations (the
20-state shaft, whose 20 x 20 propagators compile to thousands of row operations: minutes of
compilation, and a slower run than the ``vmap`` loop's; docs/benchmarks.md); and for a step
with a per-run operation that has no row rule here (a gather, a factorisation), which runs as
the ``vmap`` loop. Triangular solves have a rule (substitution row by row: the
hub observer's LU solve).
"""

from __future__ import annotations

import functools
import operator
import os
import warnings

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
    "reduce_sum": jax.lax.add_p, "reduce_max": jax.lax.max_p, "reduce_min": jax.lax.min_p,
    "reduce_and": jax.lax.and_p, "reduce_or": jax.lax.or_p, "reduce_prod": jax.lax.mul_p,
}
_CALLS = {"pjit": "jaxpr", "jit": "jaxpr", "closed_call": "call_jaxpr", "core_call": "call_jaxpr",
          "custom_jvp_call": "call_jaxpr", "custom_vjp_call": "call_jaxpr",
          "custom_vjp_call_jaxpr": "fun_jaxpr", "remat": "jaxpr", "checkpoint": "jaxpr"}


_NUMPY = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide, "neg": np.negative,
    "max": np.maximum, "min": np.minimum, "abs": np.abs, "sqrt": np.sqrt, "exp": np.exp, "log": np.log,
    "sin": np.sin, "cos": np.cos, "eq": np.equal, "ne": np.not_equal, "lt": np.less, "le": np.less_equal,
    "gt": np.greater, "ge": np.greater_equal, "and": np.bitwise_and, "or": np.bitwise_or,
    "not": np.invert, "is_finite": np.isfinite, "sign": np.sign, "add_any": np.add, "tanh": np.tanh,
    "tan": np.tan, "sinh": np.sinh, "cosh": np.cosh, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "atan2": np.arctan2, "log1p": np.log1p, "expm1": np.expm1, "pow": np.power, "square": np.square,
    "floor": np.floor, "ceil": np.ceil, "rem": np.fmod, "rsqrt": lambda x: 1.0 / np.sqrt(x),
    "logistic": lambda x: 1.0 / (1.0 + np.exp(-x)), "xor": np.bitwise_xor,
}
"""Elementwise primitives whose value on known numbers numpy computes (others: JAX, eagerly)."""
_LAX = {"add": jax.lax.add, "sub": jax.lax.sub, "mul": jax.lax.mul, "div": jax.lax.div, "max": jax.lax.max,
        "min": jax.lax.min, "and": jax.lax.bitwise_and, "or": jax.lax.bitwise_or}
"""The operations the interpreter forms itself (sums, products, reductions, substitution)."""
_ABSORB_UNIT = {"mul": (0, 1), "add": (None, 0), "and": (False, True), "or": (True, False)}
"""Binary operations folded with a known operand: ``(absorbing, unit)``, a known absorbing
operand giving itself (``0 x = 0``, ``False & x = False``), a known unit the other operand
(``and``/``or`` of booleans only: on integers they are bitwise)."""


def _known(r) -> bool:
    """Whether a row is a number known at trace time (a numpy scalar, the same for every run)."""
    return not isinstance(r, jax.Array) and np.ndim(r) == 0


def _is(r, value) -> bool:
    return _known(r) and bool(np.all(r == value))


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
    """Evaluates a per-run jaxpr on :class:`_Rows` values over ``size`` runs.

    A row is a ``(size,)`` array, or a numpy scalar where its number is known at trace time
    (a constant of the step, a loop parameter compiled in as a constant): such numbers are
    folded (``0 x = 0``, ``1 x = x``, ``x + 0 = x``, a select on a known predicate), so that a
    known zero (a weight switched off, a zero imbalance, a zero entry of an output matrix)
    costs nothing per run (module docstring).
    """

    def __init__(self, size: int):
        self.size = size

    # -- single rows
    def full(self, r, dtype):
        """A row as a ``(size,)`` array."""
        if _known(r):  # a numpy array: a constant of the program, nothing to compile now
            return np.full((self.size,), r, dtype)
        return r

    def bind(self, prim, rows, params, dtype):
        """``prim`` on rows of one shape, folded where the numbers allow (class docstring)."""
        name = prim.name
        if all(_known(r) for r in rows):
            if name in _NUMPY:
                with np.errstate(all="ignore"):
                    return np.asarray(_NUMPY[name](*rows)).astype(dtype)[()]
            with jax.ensure_compile_time_eval():
                args = [jnp.asarray(r) for r in rows]
                return np.asarray(_LAX[name](*args) if params is None else prim.bind(*args, **params))[()]
        if name in _ABSORB_UNIT and (name in ("mul", "add") or np.dtype(dtype) == np.bool_):
            a, b = rows
            absorbing, unit = _ABSORB_UNIT[name]
            if absorbing is not None and (_is(a, absorbing) or _is(b, absorbing)):
                return np.full((), absorbing, dtype)[()]
            if _is(a, unit):
                return b
            if _is(b, unit):
                return a
        elif name == "sub":
            a, b = rows
            if _is(b, 0):
                return a
            if _is(a, 0):
                return jax.lax.neg(b)
        elif name == "div":
            if _is(rows[1], 1):
                return rows[0]
        elif name == "select_n":
            pred, cases = rows[0], rows[1:]
            if _known(pred):
                return cases[int(pred)]
            if all(c is cases[0] for c in cases[1:]):
                return cases[0]
        dtypes = [jnp.result_type(r) for r in rows]
        args = [self.full(r, d) for r, d in zip(rows, dtypes)]
        if params is None:  # the interpreter's own sums and products
            return _LAX[name](*args)
        return prim.bind(*args, **params)

    def mul(self, a, b, dtype):
        return self.bind(jax.lax.mul_p, [a, b], None, dtype)

    def add(self, a, b, dtype):
        return self.bind(jax.lax.add_p, [a, b], None, dtype)

    def sub(self, a, b, dtype):
        return self.bind(jax.lax.sub_p, [a, b], None, dtype)

    # -- values
    def rows_of(self, v: _Rows, shape, dtype) -> np.ndarray:
        """``v`` broadcast to the per-run ``shape`` as an object array of rows."""
        if v.batched:
            r = v.rows
            if r.shape != tuple(shape):
                r = np.broadcast_to(r.reshape((1,) * (len(shape) - r.ndim) + r.shape), tuple(shape))
            if r.size and jnp.result_type(r.flat[0]) != dtype:  # the rows of one value share its dtype
                out = _object(r.shape)
                for idx in np.ndindex(*r.shape):
                    e = r[idx]
                    out[idx] = np.asarray(e).astype(dtype)[()] if _known(e) else e.astype(dtype)
                return out
            return r
        out = _object(shape)
        if isinstance(v.rows, jax.core.Tracer):
            a = jnp.broadcast_to(jnp.asarray(v.rows, dtype), tuple(shape))
            for idx in np.ndindex(*shape):
                out[idx] = jnp.broadcast_to(a[idx], (self.size,))
        else:
            a = np.broadcast_to(np.asarray(v.rows).astype(dtype), tuple(shape))
            for idx in np.ndindex(*shape):
                out[idx] = a[idx][()]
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
                vals = [x.rows for x in ins]
                params = eqn.primitive.get_bind_params(eqn.params)
                known = None
                if not any(isinstance(x, jax.core.Tracer) for x in vals):  # numbers known when traced
                    known = _numpy_eqn(eqn, [np.asarray(x) for x in vals])
                if known is not None:
                    outs = known if eqn.primitive.multiple_results else known[0]
                else:
                    outs = eqn.primitive.bind(*vals, **params)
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
                out[idx] = self.bind(eqn.primitive, [a[idx] for a in args], p, out_aval.dtype)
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
                        out[b, i, j] = np.zeros((), dtype)[()]
                    else:
                        out[b, i, j] = functools.reduce(lambda u, v: self.add(u, v, dtype),
                                                        [self.mul(x[b, i, k], y[b, j, k], dtype) for k in range(nc)])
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
                    acc = self.sub(acc, self.mul(a[i, j], x[j, c], dtype), dtype)
                x[i, c] = acc if p["unit_diagonal"] else self.bind(jax.lax.div_p, [acc, a[i, i]], None, dtype)
        return _Rows(x, True)

    def reduce(self, eqn, ins, op):
        """A reduction as a chain of row operations over the reduced axes."""
        axes = tuple(eqn.params["axes"])
        dtype = eqn.outvars[0].aval.dtype
        r = ins[0].rows
        keep = [d for d in range(r.ndim) if d not in axes]
        r = np.transpose(r, list(axes) + keep)
        n = int(np.prod(r.shape[:len(axes)]))
        if n == 0:
            return self.fallback(eqn, ins)
        r = r.reshape((n,) + r.shape[len(axes):])
        out = _object(r.shape[1:])
        for idx in np.ndindex(*out.shape):
            out[idx] = functools.reduce(lambda u, v: self.bind(op, [u, v], None, dtype),
                                        [r[(k,) + idx] for k in range(n)])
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


def _numpy_eqn(eqn, ins):
    """The outputs of ``eqn`` on known numpy operands computed by numpy (no XLA compilation of a
    one-off program, as JAX's eager evaluation would need), or None for a primitive not here."""
    name, p = eqn.primitive.name, eqn.params
    if not eqn.outvars:  # an effect (a host callback): nothing to compute
        return None
    aval = eqn.outvars[0].aval
    dtype = getattr(aval, "dtype", None)
    with np.errstate(all="ignore"):
        if name in _NUMPY and not eqn.primitive.multiple_results:
            return [np.asarray(_NUMPY[name](*ins)).astype(dtype)]
        if name == "integer_pow":
            return [np.asarray(ins[0] ** p["y"]).astype(dtype)]
        if name == "convert_element_type":
            return [np.asarray(ins[0]).astype(p["new_dtype"])]
        if name == "broadcast_in_dim":
            shape, dims = tuple(p["shape"]), tuple(p["broadcast_dimensions"])
            x = ins[0].reshape([ins[0].shape[dims.index(d)] if d in dims else 1 for d in range(len(shape))])
            return [np.broadcast_to(x, shape).copy()]
        if name == "reshape" and p.get("dimensions") is None:
            return [ins[0].reshape(tuple(p["new_sizes"]))]
        if name == "squeeze":
            return [np.squeeze(ins[0], axis=tuple(p["dimensions"]))]
        if name == "expand_dims":
            return [np.expand_dims(ins[0], tuple(p["dimensions"]))]
        if name == "transpose":
            return [np.transpose(ins[0], tuple(p["permutation"]))]
        if name == "slice":
            strides = p["strides"] or (1,) * len(p["start_indices"])
            return [ins[0][tuple(slice(a, b, c) for a, b, c in zip(p["start_indices"], p["limit_indices"], strides))]]
        if name == "concatenate":
            return [np.concatenate(ins, axis=p["dimension"]).astype(dtype)]
        if name == "select_n":
            return [np.choose(np.asarray(ins[0], dtype=int), ins[1:]).astype(dtype)]
        if name in ("reduce_sum", "reduce_max", "reduce_min", "reduce_and", "reduce_or"):
            f = {"reduce_sum": np.sum, "reduce_max": np.max, "reduce_min": np.min, "reduce_and": np.all,
                 "reduce_or": np.any}[name]
            return [np.asarray(f(ins[0], axis=tuple(p["axes"]))).astype(dtype)]
        if name == "dot_general":
            (lc, rc), (lb, rb) = p["dimension_numbers"]
            if lb or rb:
                return None
            return [np.asarray(np.tensordot(ins[0], ins[1], axes=(tuple(lc), tuple(rc)))).astype(dtype)]
        if name == "copy" or name == "copy_p":
            return [np.array(ins[0])]
        if name == "rev":
            return [np.flip(ins[0], axis=tuple(p["dimensions"]))]
        if name == "iota":
            shape, dim = tuple(p["shape"]), p["dimension"]
            r = np.arange(shape[dim]).reshape([-1 if d == dim else 1 for d in range(len(shape))])
            return [np.broadcast_to(r, shape).astype(p["dtype"])]
        if name == "stack":
            return [np.stack(ins, axis=p["axis"]).astype(dtype)]
        if name == "split":
            return list(np.split(ins[0], np.cumsum(p["sizes"])[:-1], axis=p["axis"]))
        if name == "unstack":
            return [np.take(ins[0], i, axis=p["axis"]) for i in range(ins[0].shape[p["axis"]])]
        if name == "pad":
            config = p["padding_config"]
            if any(lo < 0 or hi < 0 or interior for lo, hi, interior in config):
                return None
            return [np.pad(ins[0], [(lo, hi) for lo, hi, _ in config], constant_values=ins[1]).astype(dtype)]
    return None


_PLAIN = False
"""Set while :func:`scan_fixed` traces a body only to read its jaxpr (:func:`scan` is then
``lax.scan``: the rows are evaluated once, when the loop itself is traced)."""


def _known_eval(jaxpr, consts, args) -> list:
    """Which values of ``jaxpr`` are known at trace time: each a numpy array or None (not
    known), from known ``consts`` and ``args`` (numpy arrays or None). Known operands are
    computed; a product with a known zero is a zero, a select between equal known values is
    that value; calls and scans are followed (:func:`_fixed_carries`)."""
    env = {}

    def read(v):
        if isinstance(v, Literal):
            return np.asarray(v.val, dtype=v.aval.dtype)
        return env.get(v)

    env.update(zip(jaxpr.constvars, consts))
    env.update(zip(jaxpr.invars, args))
    for eqn in jaxpr.eqns:
        env.update(zip(eqn.outvars, _known_eqn(eqn, [read(v) for v in eqn.invars])))
    return [read(v) for v in jaxpr.outvars]


def _closed_known(closed):
    return [None if _tracer(c) else np.asarray(c) for c in closed.consts]


def _known_eqn(eqn, ins) -> list:
    name, p = eqn.primitive.name, eqn.params
    none = [None] * len(eqn.outvars)
    inner = p.get(_CALLS.get(name, ""), p.get("call") if name == "custom_vmap_call" else None)
    if inner is not None:
        return _known_eval(inner.jaxpr, _closed_known(inner), ins) if hasattr(inner, "jaxpr") else \
            _known_eval(inner, [], ins)
    if name == "scan":
        body, nconst, ncarry = p["jaxpr"], p["num_consts"], p["num_carry"]
        consts, init = ins[:nconst], ins[nconst:nconst + ncarry]
        fixed = _fixed_carries(body.jaxpr, _closed_known(body), init, len(ins) - nconst - ncarry, lead=consts)
        return [init[i] if i in fixed else None for i in range(ncarry)] + [None] * (len(eqn.outvars) - ncarry)
    if all(x is not None for x in ins):
        out = _numpy_eqn(eqn, ins)  # anything else on known numbers: taken as not known
        return none if out is None else out
    aval = eqn.outvars[0].aval
    zero = any(x is not None and x.size and not np.any(x) for x in ins)
    if name in ("mul", "dot_general") and zero:
        return [np.zeros(aval.shape, aval.dtype)]
    if name == "and" and zero:
        return [np.zeros(aval.shape, aval.dtype)]
    if name == "select_n":
        cases = ins[1:]
        if ins[0] is not None and ins[0].ndim == 0:
            c = cases[int(ins[0])]
            return [None if c is None else np.broadcast_to(c, aval.shape)]
        if all(c is not None for c in cases) and all(np.array_equal(c, cases[0]) for c in cases[1:]):
            return [np.broadcast_to(cases[0], aval.shape)]
    return none


def _fixed_carries(jaxpr, consts, init, n_xs: int, lead=()) -> set:
    """The carries of a loop body ``jaxpr`` (invars: ``lead``'s values, the carries, then ``n_xs``
    scanned inputs; a ``scan``'s body takes its constants as leading invars) that
    keep their known initial values: assume every known one does, evaluate the body once with
    them (:func:`_known_eval`) and drop those whose new value is not their own, until none
    is dropped (then each is its own value again given only the others: for the whole loop)."""
    nc = len(init)
    fixed = {i for i, a in enumerate(init) if a is not None}
    while fixed:
        outs = _known_eval(jaxpr, consts, list(lead) + [init[i] if i in fixed else None for i in range(nc)]
                           + [None] * n_xs)
        same = {i for i in fixed if outs[i] is not None and outs[i].dtype == init[i].dtype
                and outs[i].shape == init[i].shape and np.array_equal(outs[i], init[i])}
        if same == fixed:
            return fixed
        fixed = same
    return fixed


def known(fn, *args):
    """``fn(*args)`` with every output leaf that depends only on numbers known at trace time
    computed by numpy (:func:`_known_eval`), the others as traced: so that a value computed from
    a sweep's constants (``rotorjax.sweep._Constants``) stays known to :func:`scan`'s rows,
    without compiling a one-off program per operation (as ``jax.ensure_compile_time_eval``
    would). ``args``: arrays (known where not traced)."""
    out = fn(*args)
    if not enabled():
        return out
    leaves, tree = jax.tree.flatten(out)
    closed = jax.make_jaxpr(fn)(*args)
    values = _known_eval(closed.jaxpr, _closed_known(closed),
                         [None if _tracer(a) else np.asarray(a) for a in jax.tree.leaves(args)])
    return jax.tree.unflatten(tree, [o if v is None else v for o, v in zip(leaves, values)])


def scan_fixed(body, init, xs, length: int):
    """``jax.lax.scan(body, init, xs, length=length)`` with the carries that keep known initial
    values (:func:`_fixed_carries`) closed over as constants instead of carried, where
    :func:`enabled`: a loop inside ``body`` (:func:`scan`) then sees them as known numbers (an
    adaptation law switched off keeps its zero gains, whose products the rows fold)."""
    init_leaves, init_tree = jax.tree.flatten(init)
    known = [None if _tracer(a) else np.asarray(a) for a in init_leaves]
    if not enabled() or all(k is None for k in known):
        return jax.lax.scan(body, init, xs, length=length)
    xs_leaves, xs_tree = jax.tree.flatten(xs)
    nc = len(init_leaves)

    def flat_body(*args):
        c1, y = body(init_tree.unflatten(args[:nc]), xs_tree.unflatten(args[nc:]))
        return list(init_tree.flatten_up_to(c1)) + jax.tree.leaves(y)

    avals = [jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a)) for a in init_leaves]
    avals += [jax.ShapeDtypeStruct(jnp.shape(a)[1:], jnp.result_type(a)) for a in xs_leaves]
    global _PLAIN
    plain, _PLAIN = _PLAIN, True  # the body's inner loops as plain scans: only their jaxpr is read here
    try:
        closed = jax.make_jaxpr(flat_body)(*avals)
    finally:
        _PLAIN = plain
    fixed = _fixed_carries(closed.jaxpr, _closed_known(closed), known, len(xs_leaves))
    if not fixed:
        return jax.lax.scan(body, init, xs, length=length)
    live = [i for i in range(nc) if i not in fixed]

    def merged(carry):
        full = list(known)
        for i, a in zip(live, carry):
            full[i] = a
        with jax.ensure_compile_time_eval():  # known to the body as it is traced
            return init_tree.unflatten([jnp.asarray(a) if i in fixed else a for i, a in enumerate(full)])

    def f(carry, x):
        c1, y = body(merged(carry), x)
        leaves = init_tree.flatten_up_to(c1)
        return [leaves[i] for i in live], y

    carry, ys = jax.lax.scan(f, [init_leaves[i] for i in live], xs, length=length)
    return merged(carry), ys


_fallback_warned = False
"""Whether :func:`_warn_fallback` has warned in this process."""


def _warn_fallback(exc: Exception) -> None:
    """One ``RuntimeWarning`` per process that the row evaluation failed (``exc``: a JAX whose
    jaxprs differ from those the interpreter reads, or a bug) and the batch runs as the ``vmap``
    loop: the same numbers, without the rows' speed."""
    global _fallback_warned
    if not _fallback_warned:
        _fallback_warned = True
        import warnings

        warnings.warn(f"rotorjax: the row evaluation of a batch failed ({type(exc).__name__}: {exc}); "
                      "the batch runs as the vmap loop (same results, slower)", RuntimeWarning, stacklevel=2)


def _tracer(a) -> bool:
    return isinstance(a, jax.core.Tracer)


def _skipped(f, carry, xs, length: int):
    """``(carry, ys)`` of a scan of ``f`` whose carry is a fixed point: ``carry`` itself, and the
    ``y`` of one evaluation of ``f`` (at the first ``x``) for each of the ``length`` steps."""
    x0 = jax.tree.map(lambda a: a[0], xs)
    _, y = f(carry, x0)
    return carry, jax.tree.map(lambda a: jnp.broadcast_to(a, (length,) + jnp.shape(a)), y)


def _vmapped(fn, size, batched, args, all_idle):
    """``jax.vmap(fn)`` over the batched ``args`` (``batched`` their flags), every output
    batched; with ``all_idle`` (a bool), a branch that skips the scan (:func:`_skipped`, through
    ``fn``'s own body: ``fn(consts, init, xs, skip=False)`` is the scan, ``skip=True`` its skip)."""
    axes = tuple(jax.tree.map(lambda b: 0 if b else None, batched))

    def run(args, skip=False):
        return jax.vmap(lambda *z: fn(*z, skip=skip), in_axes=axes, axis_size=size)(*args)

    if all_idle is None:
        return run(args)
    return jax.lax.cond(all_idle, lambda a: run(a, skip=True), run, args)


def scan(body, init, xs, length: int, idle=None, rows: bool = True):
    """``jax.lax.scan(body, init, xs, length=length)`` of one run; as rows under ``jax.vmap``
    where :func:`enabled` (module docstring).

    ``body(carry, x) -> (carry, y)`` as for ``lax.scan`` (it may close over per-run values);
    ``init``, ``xs`` pytrees of arrays (``xs`` with a leading axis ``length``). Returns
    ``(carry, ys)`` as ``lax.scan`` does, with the same values up to rounding.

    ``idle(carry) -> bool[]`` (optional) marks a run the loop has finished with: for such a
    carry, ``body(carry, x)`` must return ``carry`` itself and a ``y`` that does not depend on
    ``x`` (a run frozen at the clearance). Where every run of a batch under ``vmap`` is idle at
    the start, the scan is skipped: the carry is returned as it is and ``y`` of one evaluation of
    ``body`` stands for every step. Nothing changes in the numbers (the ``y`` is the body's own);
    a batch whose runs all stopped early costs one step per scan. One run outside ``vmap``, and
    a batch evaluated as rows, run every scan (for rows the branch cost more than it saved).
    ``rows=False``: never as rows (a batch under ``vmap``; only the skip of idle batches).
    """
    rows = rows and enabled()
    if _PLAIN or (idle is None and not rows):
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
    jaxpr, all_consts = closed.jaxpr, list(closed.consts)
    carry_avals = [v.aval for v in jaxpr.invars[:nc]]
    y_avals = [v.aval for v in jaxpr.outvars[nc:]]
    # numbers known at trace time (not traced: the step's constants, a loop compiled in as
    # constants) are closed over, not passed: they stay known to the row evaluation
    dyn_c = [i for i, c in enumerate(all_consts) if _tracer(c)]
    dyn_i = [i for i, a in enumerate(init_leaves) if _tracer(a)]
    known_c = {i: np.asarray(c) for i, c in enumerate(all_consts) if not _tracer(c)}
    known_i = {i: np.asarray(a) for i, a in enumerate(init_leaves) if not _tracer(a)}

    def merged(known, values, n):
        out, it = [None] * n, iter(values)
        for i in range(n):
            out[i] = known[i] if i in known else next(it)
        return out

    def plain_f(consts):
        consts_full = merged(known_c, consts, len(all_consts))

        def f(c, x):
            out = jax.core.eval_jaxpr(jaxpr, consts_full, *c, *x)
            return list(out[:nc]), list(out[nc:])

        return f

    def plain_all(consts, init_dyn, xs_leaves, skip=False):
        """One run's scan, every step (a stopped run alone costs little); ``skip``: the scan of a
        fixed point (:func:`_skipped`), for a batch whose runs are all idle."""
        f, init_full = plain_f(consts), merged(known_i, init_dyn, nc)
        if skip:
            return _skipped(f, init_full, list(xs_leaves), length)
        return jax.lax.scan(f, init_full, list(xs_leaves), length=length)

    def plain(consts, init_dyn, xs_leaves):  # the three arrays only (custom_vmap and jvp trace all)
        return plain_all(consts, init_dyn, xs_leaves)

    def idle_flag(init_full, batched, size):
        """Whether every run of the batch is idle."""
        def one(*leaves):
            return jnp.asarray(idle(init_tree.unflatten(leaves)), dtype=bool)

        axes = tuple(0 if b else None for b in batched)
        return jnp.all(jax.vmap(one, in_axes=axes, axis_size=size)(*init_full))

    consts = [all_consts[i] for i in dyn_c]
    init_dyn = [init_leaves[i] for i in dyn_i]

    def as_rows(size, batched, consts, init_dyn, xs_leaves):
        fixed_leaves = _fixed_carries(jaxpr, [known_c.get(i) for i in range(len(all_consts))],
                                      [known_i.get(i) for i in range(nc)], len(xs_leaves))
        interp = _Interpreter(size)
        cb, ib, xb = batched
        consts_b = merged({i: False for i in known_c}, cb, len(all_consts))
        init_b = merged({i: False for i in known_i}, ib, nc)
        consts_full = merged(known_c, consts, len(all_consts))
        init_full = merged(known_i, init_dyn, nc)
        consts_r = [_Rows(interp.split_rows(c), True) if b else _Rows(c, False) for c, b in zip(consts_full, consts_b)]
        # every carried value as a flat list of rows (a carry that starts shared need not stay
        # so); each batched scanned input as rows (length, size)
        init_rows = [interp.split_rows(a) if b else interp.rows_of(_Rows(a, False), av.shape, av.dtype)
                     for a, b, av in zip(init_full, init_b, carry_avals)]
        shapes = [r.shape for r in init_rows]
        flat_init = [r for rows in init_rows for r in rows.reshape(-1)]
        dtypes = [av.dtype for av, rows in zip(carry_avals, init_rows) for _ in range(rows.size)]
        xs_in = []
        for a, b in zip(xs_leaves, xb):
            if b:  # (size, length, *shape) -> rows (length, size)
                flat = jnp.moveaxis(a, 0, -1).reshape(length, -1, size)
                xs_in.append([flat[:, i] for i in range(flat.shape[1])])
            else:
                xs_in.append(a)

        def step(carry, x):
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

        # carried numbers that the step leaves as they are (:func:`_fixed_carries`) stay known
        fixed, k = set(), 0
        for leaf, rows in enumerate(init_rows):
            if leaf in fixed_leaves:
                fixed.update(range(k, k + rows.size))
            k += rows.size
        live = [i for i in range(len(flat_init)) if i not in fixed]

        def f(carry, x):
            full = list(flat_init)
            for i, r in zip(live, carry):
                full[i] = r
            c1, ys = step(full, x)
            return ([interp.full(c1[i], dtypes[i]) for i in live],
                    [[interp.full(r, av.dtype) for r in rows] for rows, av in zip(ys, y_avals)])

        # (no skip of idle batches here: a branch around the rows' scan cost the 10,000-run
        # Jeffcott sweep 1.14x its time, more than the skip saved; under vmap it costs
        # compilation time only, docs/sweeps.md)
        c0 = [interp.full(flat_init[i], dtypes[i]) for i in live]
        c_live, ys_rows = jax.lax.scan(f, c0, xs_in, length=length)
        c_rows = list(flat_init)
        for i, r in zip(live, c_live):
            c_rows[i] = r
        c_rows = [interp.full(r, d) for r, d in zip(c_rows, dtypes)]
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
    def _rule(size, batched, consts, init_dyn, xs_leaves):
        def under_vmap():
            all_idle = None if idle is None else idle_flag(
                merged(known_i, init_dyn, nc), merged({i: False for i in known_i}, batched[1], nc), size)
            return _vmapped(plain_all, size, batched, (consts, init_dyn, xs_leaves), all_idle)

        out = None
        if rows:  # unless the step is too large (the body as traced above, not traced again)
            try:
                if _element_ops(jaxpr) <= MAX_ELEMENT_OPS:
                    out = as_rows(size, batched, consts, init_dyn, xs_leaves)
            except _NoRule:  # e.g. a linear solve in the step: the whole batch under vmap
                pass
            except Exception as exc:  # noqa: BLE001 - any other failure of the rows: the vmap loop
                _warn_fallback(exc)
        if out is None:
            out = under_vmap()
        return out, jax.tree.map(lambda _: True, out)

    @jax.custom_jvp
    def fused(consts, init_dyn, xs_leaves):
        return minor(consts, init_dyn, xs_leaves)

    @fused.defjvp
    def _jvp(primals, tangents):
        return jax.jvp(plain, primals, tangents)

    carry, ys = fused(consts, init_dyn, xs_leaves)
    return init_tree.unflatten(carry), y_tree[0].unflatten(ys)
