import jax
import pytest

import rotorjax


@pytest.fixture(scope="session")
def sim():
    """One jitted simulate shared by the tests (compiles once per loop structure)."""
    return jax.jit(rotorjax.simulate, static_argnums=(2, 3))
