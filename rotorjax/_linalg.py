"""Small linear-algebra helpers shared by the integrators and controllers."""

import jax.numpy as jnp


def mv(M, v):
    """Matrix-vector product ``M @ v`` (M (..., m, n), v (..., n)) -> (..., m).

    The one place to choose how small products are formed under ``vmap``.
    Measured (Jeffcott, 1000 ETDRK4 runs, 2-core CPU): a broadcast multiply and
    sum was 1.7x SLOWER than ``matmul`` (17.7 s vs 10.5 s), so it is ``matmul``.
    """
    return jnp.matmul(M, v[..., None])[..., 0]
