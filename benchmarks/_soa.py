"""Batch-minor evaluation of the fixed-step loop under ``jax.vmap`` ("struct of arrays"): an
experiment timed by ``bench_soa.py``, not part of the library.

Why it was tried
----------------
A sweep advances thousands of runs of a small loop (4 to 20 plant states, a few controller
gains). Under ``jax.vmap`` every per-run array gets the batch as its leading axis, and XLA:CPU
emits each small operation of the step (a 2 x 3 gain times a 3-vector, a 4 x 4 propagator times
a state) as its own loop over the batch, whose inner trip counts are 2, 3 or 4.

:func:`scan` runs the same loop with every per-run value held as an array ``shape + (batch,)``,
the runs the minor (contiguous) axis: the step's jaxpr is interpreted operation by operation,
products unrolled into multiply-adds of whole batch rows, reductions unrolled, so every
operation of the step is elementwise over the runs and vectorises across them. Nothing is
approximated: per run the operations are those of the jaxpr, so the numbers equal the ``vmap``
loop's up to the rounding of reassociated sums (``bench_soa.py`` compares them).

Outside ``vmap`` and for derivatives (``custom_jvp``) the plain ``lax.scan`` runs. A step above
:data:`MAX_ELEMENT_OPS` per-run element operations (the 20-state shaft's propagators) keeps the
``vmap`` loop. Primitives without a rule here run under ``vmap`` on batch-major operands.
"""

from __future__ import annotations

import functools
import operator

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Literal

MAX_ELEMENT_OPS = 6000
"""Largest per-run count of element operations of a step that :func:`scan` evaluates batch-minor
(more: the ``vmap`` loop)."""

_ELEMENTWISE = frozenset("""
add sub mul div neg max min pow integer_pow sin cos tan asin acos atan atan2 sinh cosh tanh exp
exp2 log log1p expm1 sqrt rsqrt cbrt abs sign floor ceil round is_finite eq ne lt le gt ge and
or not xor select_n convert_element_type nextafter logistic erf erfc square rem clamp copy
copy_p reduce_precision shift_left shift_right_logical shift_right_arithmetic population_count
""".split())
_REDUCERS = {
    "reduce_sum": operator.add, "reduce_max": jnp.maximum, "reduce_min": jnp.minimum,
    "reduce_and": jnp.logical_and, "reduce_or": jnp.logical_or, "reduce_prod": operator.mul,
}
_CALLS = {"pjit": "jaxpr", "closed_call": "call_jaxpr", "core_call": "call_jaxpr",
          "custom_jvp_call": "call_jaxpr", "custom_vjp_call": "call_jaxpr",
          "custom_vjp_call_jaxpr": "fun_jaxpr", "remat": "jaxpr", "checkpoint": "jaxpr"}


class _Val:
    """A per-run value of shape ``shape``: ``array`` of shape ``shape + (size,)`` (``batched``,
    the runs the minor axis) or ``shape`` (the same for every run)."""

    __slots__ = ("array", "batched")

    def __init__(self, array, batched: bool):
        self.array, self.batched = array, batched


class _Interpreter:
    """Evaluates a per-run jaxpr on :class:`_Val` values, the runs the minor axis of each array."""

    def __init__(self, size: int):
        self.size = size

    def minor(self, v: _Val, shape, dtype):
        """``v`` broadcast to per-run ``shape`` as a batched ``shape + (size,)`` array of ``dtype``."""
        a = jnp.asarray(v.array, dtype)
        if v.batched:
            lead = a.shape[:-1]
            a = a.reshape((1,) * (len(shape) - len(lead)) + lead + (self.size,))
            return jnp.broadcast_to(a, tuple(shape) + (self.size,))
        a = a.reshape((1,) * (len(shape) - a.ndim) + a.shape)
        return jnp.broadcast_to(a[..., None], tuple(shape) + (self.size,))

    def run(self, jaxpr, consts, args):
        env = {}

        def read(v):
            if isinstance(v, Literal):
                return _Val(np.asarray(v.val, dtype=v.aval.dtype), False)
            return env[v]

        for v, val in zip(jaxpr.constvars, consts):
            env[v] = val
        for v, val in zip(jaxpr.invars, args):
            env[v] = val
        for eqn in jaxpr.eqns:
            ins = [read(v) for v in eqn.invars]
            if not any(x.batched for x in ins):
                outs = eqn.primitive.bind(*[x.array for x in ins], **eqn.params)
                outs = [_Val(o, False) for o in (outs if eqn.primitive.multiple_results else [outs])]
            else:
                outs = self.eqn(eqn, ins)
                if not eqn.primitive.multiple_results:
                    outs = [outs]
            for v, o in zip(eqn.outvars, outs):
                env[v] = o
        return [read(v) for v in jaxpr.outvars]

    def eqn(self, eqn, ins):
        name, p, size = eqn.primitive.name, eqn.params, self.size
        if name in _ELEMENTWISE and not eqn.primitive.multiple_results:
            shape = eqn.outvars[0].aval.shape
            args = [self.minor(x, shape, v.aval.dtype) for x, v in zip(ins, eqn.invars)]
            return _Val(eqn.primitive.bind(*args, **p), True)
        if name in _CALLS and _CALLS[name] in p:
            inner = p[_CALLS[name]]
            if hasattr(inner, "jaxpr"):  # a ClosedJaxpr
                outs = self.run(inner.jaxpr, [_Val(c, False) for c in inner.consts], ins)
            else:
                outs = self.run(inner, [], ins)
            return outs if eqn.primitive.multiple_results else outs[0]
        a = ins[0].array if ins else None
        if name == "broadcast_in_dim" and len(ins) == 1:
            shape = tuple(p["shape"])
            return _Val(jax.lax.broadcast_in_dim(a, shape + (size,), tuple(p["broadcast_dimensions"]) + (len(shape),)),
                        True)
        if name == "reshape" and p.get("dimensions") is None:
            return _Val(a.reshape(tuple(p["new_sizes"]) + (size,)), True)
        if name == "squeeze":
            return _Val(jnp.squeeze(a, axis=tuple(p["dimensions"])), True)
        if name == "transpose":
            perm = tuple(p["permutation"])
            return _Val(jnp.transpose(a, perm + (len(perm),)), True)
        if name == "slice":
            strides = p["strides"] or (1,) * len(p["start_indices"])
            return _Val(jax.lax.slice(a, tuple(p["start_indices"]) + (0,), tuple(p["limit_indices"]) + (size,),
                                      tuple(strides) + (1,)), True)
        if name == "concatenate":
            args = [self.minor(x, v.aval.shape, v.aval.dtype) for x, v in zip(ins, eqn.invars)]
            return _Val(jax.lax.concatenate(args, p["dimension"]), True)
        if name == "rev":
            return _Val(jax.lax.rev(a, tuple(p["dimensions"])), True)
        if name == "split":
            return [_Val(o, True) for o in jax.lax.split(a, tuple(p["sizes"]), p["axis"])]
        if name == "dot_general":
            return self.dot_general(eqn, ins)
        if name in _REDUCERS:
            return self.reduce(eqn, ins, _REDUCERS[name])
        return self.fallback(eqn, ins)

    def dot_general(self, eqn, ins):
        """The contraction unrolled into broadcast multiply-adds over the minor batch axis."""
        (lc, rc), (lb, rb) = eqn.params["dimension_numbers"]
        lv, rv = eqn.invars
        dtype = eqn.outvars[0].aval.dtype
        x = self.minor(ins[0], lv.aval.shape, dtype)
        y = self.minor(ins[1], rv.aval.shape, dtype)
        lf = [d for d in range(len(lv.aval.shape)) if d not in lc and d not in lb]
        rf = [d for d in range(len(rv.aval.shape)) if d not in rc and d not in rb]
        n = self.size
        x = jnp.transpose(x, list(lb) + lf + list(lc) + [x.ndim - 1])
        y = jnp.transpose(y, list(rb) + rf + list(rc) + [y.ndim - 1])
        bshape = x.shape[:len(lb)]
        lfs, rfs = x.shape[len(lb):len(lb) + len(lf)], y.shape[len(rb):len(rb) + len(rf)]
        nb, nl, nr = int(np.prod(bshape)), int(np.prod(lfs)), int(np.prod(rfs))
        nc = int(np.prod(x.shape[len(lb) + len(lf):-1]))
        x = x.reshape(nb, nl, 1, nc, n)
        y = y.reshape(nb, 1, nr, nc, n)
        if nc == 0:
            out = jnp.zeros((nb, nl, nr, n), dtype)
        else:
            out = functools.reduce(operator.add, [x[:, :, :, k] * y[:, :, :, k] for k in range(nc)])
        return _Val(out.reshape(tuple(bshape) + tuple(lfs) + tuple(rfs) + (n,)), True)

    def reduce(self, eqn, ins, op):
        """A reduction unrolled over the reduced (non-minor) axes."""
        axes = tuple(eqn.params["axes"])
        dtype = eqn.outvars[0].aval.dtype
        a = ins[0].array
        keep = [d for d in range(a.ndim - 1) if d not in axes]
        a = jnp.transpose(a, list(axes) + keep + [a.ndim - 1])
        r = int(np.prod([a.shape[i] for i in range(len(axes))]))
        if r == 0:
            return self.fallback(eqn, ins)
        a = a.reshape((r,) + a.shape[len(axes):])
        return _Val(functools.reduce(op, [a[k] for k in range(r)]).astype(dtype), True)

    def fallback(self, eqn, ins):
        """An operation without a rule here: run under ``vmap`` on batch-major operands."""
        arrays = [jnp.moveaxis(x.array, -1, 0) if x.batched else x.array for x in ins]

        def f(*a):
            return eqn.primitive.bind(*a, **eqn.params)

        outs = jax.vmap(f, in_axes=[0 if x.batched else None for x in ins])(*arrays)
        if not eqn.primitive.multiple_results:
            return _Val(jnp.moveaxis(outs, 0, -1), True)
        return [_Val(jnp.moveaxis(o, 0, -1), True) for o in outs]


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
    """``jax.lax.scan(body, init, xs, length=length)`` of one run; batch-minor under ``jax.vmap``.

    ``body(carry, x) -> (carry, y)`` as for ``lax.scan`` (it may close over per-run values).
    Returns ``(carry, ys)`` as ``lax.scan`` does, with the same values (module docstring).
    """
    init_leaves, init_tree = jax.tree.flatten(init)
    xs_leaves, xs_tree = jax.tree.flatten(xs)
    nc = len(init_leaves)
    y_tree = []

    def flat_body(*args):
        c1, y = body(init_tree.unflatten(args[:nc]), xs_tree.unflatten(args[nc:]))
        c1_leaves = init_tree.flatten_up_to(c1)
        y_leaves, tree = jax.tree.flatten(y)
        y_tree.append(tree)
        return list(c1_leaves) + list(y_leaves)

    avals = [jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a)) for a in init_leaves]
    avals += [jax.ShapeDtypeStruct(jnp.shape(a)[1:], jnp.result_type(a)) for a in xs_leaves]
    closed = jax.make_jaxpr(flat_body)(*avals)
    jaxpr, consts = closed.jaxpr, list(closed.consts)
    carry_types = [(v.aval.shape, v.aval.dtype) for v in jaxpr.invars[:nc]]

    def plain(consts, init_leaves, xs_leaves):
        def f(c, x):
            out = jax.core.eval_jaxpr(jaxpr, consts, *c, *x)
            return list(out[:nc]), list(out[nc:])

        return jax.lax.scan(f, list(init_leaves), list(xs_leaves), length=length)

    def soa(size, batched, consts, init_leaves, xs_leaves):
        interp = _Interpreter(size)
        cb, ib, xb = batched
        consts_v = [_Val(jnp.moveaxis(c, 0, -1), True) if b else _Val(c, False) for c, b in zip(consts, cb)]
        # every carried value batched: a carry that starts shared need not stay so
        init_m = [jnp.moveaxis(a, 0, -1) if b else interp.minor(_Val(a, False), t[0], t[1])
                  for a, b, t in zip(init_leaves, ib, carry_types)]
        # the scanned inputs per step: (length, *shape, size) (batched) or (length, *shape)
        xs_m = [jnp.moveaxis(jnp.moveaxis(a, 0, 1), 1, -1) if b else a for a, b in zip(xs_leaves, xb)]
        y_types = [(v.aval.shape, v.aval.dtype) for v in jaxpr.outvars[nc:]]

        def f(c, x):
            args = [_Val(a, True) for a in c] + [_Val(a, b) for a, b in zip(x, xb)]
            outs = interp.run(jaxpr, consts_v, args)
            c1 = [interp.minor(o, t[0], t[1]) for o, t in zip(outs[:nc], carry_types)]
            ys = [interp.minor(o, t[0], t[1]) for o, t in zip(outs[nc:], y_types)]
            return c1, ys

        c_m, ys_m = jax.lax.scan(f, init_m, xs_m, length=length)
        carry = [jnp.moveaxis(a, -1, 0) for a in c_m]
        ys = [jnp.moveaxis(a, -1, 0) for a in ys_m]
        return carry, ys

    if _element_ops(jaxpr) > MAX_ELEMENT_OPS:
        fused = plain
    else:
        minor = jax.custom_batching.custom_vmap(plain)

        @minor.def_vmap
        def _rule(size, batched, consts, init_leaves, xs_leaves):
            out = soa(size, batched, consts, init_leaves, xs_leaves)
            return out, jax.tree.map(lambda _: True, out)

        @jax.custom_jvp
        def fused(consts, init_leaves, xs_leaves):
            return minor(consts, init_leaves, xs_leaves)

        @fused.defjvp
        def _jvp(primals, tangents):
            return jax.jvp(plain, primals, tangents)

    carry, ys = fused(consts, init_leaves, xs_leaves)
    return init_tree.unflatten(carry), y_tree[0].unflatten(ys)
