"""Small linear-algebra helpers shared by the integrators and controllers."""

import jax
import jax.numpy as jnp
import numpy as np


def as_array(x, dtype=None):
    """``jnp.asarray(x, dtype)`` without compiling: a concrete value (a number, a numpy array) is put
    on the device as it is (``jnp.asarray`` compiles a small conversion program for each new shape
    and dtype, which a command that starts from stored programs would pay at every start); a traced
    value goes through ``jnp.asarray``. Same array, same dtype."""
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, dtype=dtype)
    return jax.device_put(np.asarray(x, dtype=dtype))


def mv(M, v):
    """Matrix-vector product ``M @ v`` (M (..., m, n), v (..., n)) -> (..., m).

    The one place to choose how small products are formed under ``vmap``: in the batched ETDRK4
    loop of a sweep a broadcast multiply and sum is faster than ``matmul`` for matrices of at
    most :data:`SMALL` entries, ``matmul`` for larger ones (timed in docs/benchmarks.md).
    """
    if M.shape[-2] * M.shape[-1] <= SMALL:
        return jnp.sum(M * v[..., None, :], axis=-1)
    return jnp.matmul(M, v[..., None])[..., 0]


SMALL = 8
"""The largest matrix (entries) :func:`mv` forms as a broadcast multiply and sum."""


def expm_fixed(M, max_squarings: int = 24, degree: int = 16):
    """Matrix exponential by scaling and squaring with a STATIC loop.

    ``jax.scipy.linalg.expm`` picks its squarings with data-dependent control
    flow; under ``vmap`` inside the long ``lax.scan`` that program deadlocked
    XLA:CPU (jax 0.10.2, measured). Here ``s = ceil(log2 |M|_1)`` (clipped to
    0..24) sets the scale ``M / 2^s``, a degree-16 Taylor polynomial (Horner)
    approximates the exponential of the scaled matrix (norm <= 1: truncation
    < 1e-14), and 24 masked squarings apply the first ``s`` of them. Checked
    against scipy's expm in the tests.
    """
    norm = jnp.max(jnp.sum(jnp.abs(M), axis=0))
    s = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300))), 0, max_squarings)
    A = M / (2.0**s)
    eye = jnp.eye(M.shape[0], dtype=M.dtype)
    E = eye
    for j in range(degree, 0, -1):
        E = eye + (A @ E) / j
    for i in range(max_squarings):
        E = jnp.where(i < s, E @ E, E)
    return E
