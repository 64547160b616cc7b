"""AMB force law (Eq. 3.2) and its linearisation (Eq. 3.4-3.9).

References: jax.grad of the nonlinear force (independent of the closed form), and
the listings' published numbers Kx = 5508.1 N/m, Ki = 11.02 N/A (Table 5.2).
"""

import jax
import numpy as np
import pytest

import rotorjax
from rotorjax import AMBCoil, amb_force, linearise


@pytest.mark.parametrize("convention", ["listings", "eq3.2"])
@pytest.mark.parametrize("coil", [dict(), dict(N=200, Ag=5e-4, d=1e-3, IB=2.5)])
def test_linearisation_equals_derivative_of_force(coil, convention):
    c = AMBCoil(**coil, convention=convention)
    Kx, Ki = linearise(c)
    dFdx = jax.grad(lambda x: amb_force(c, x, 0.0))(0.0)
    dFdi = jax.grad(lambda i: amb_force(c, 0.0, i))(0.0)
    np.testing.assert_allclose(float(Kx), float(dFdx), rtol=1e-12)
    np.testing.assert_allclose(float(Ki), float(dFdi), rtol=1e-12)


def test_listing_values_and_factor_four():
    Kx, Ki = linearise(AMBCoil())
    assert abs(float(Kx) - 5508.1) < 0.05  # jeff1.m / Table 5.2
    assert abs(float(Ki) - 11.02) < 0.005
    Kx4, Ki4 = linearise(AMBCoil(convention="eq3.2"))
    np.testing.assert_allclose([float(Kx4), float(Ki4)], [4 * float(Kx), 4 * float(Ki)], rtol=1e-14)


def test_force_is_odd_and_linear_near_centre():
    c = AMBCoil()
    Kx, Ki = linearise(c)
    x, i = 1e-6, 1e-3
    f = float(amb_force(c, x, i))
    assert abs(f - (float(Kx) * x + float(Ki) * i)) < 1e-3 * abs(f)
    assert float(amb_force(c, -x, -i)) == pytest.approx(-f, rel=1e-12)


@pytest.mark.parametrize("bad", [dict(N=-1), dict(d=0.0), dict(Ag=float("nan")), dict(convention="x")])
def test_bad_coil(bad):
    with pytest.raises(ValueError):
        AMBCoil(**bad)


def test_jeffcott_defaults_use_coil_values():
    Kx, Ki = linearise(AMBCoil())
    p = rotorjax.JeffcottPlant()
    np.testing.assert_allclose([p.Kx, p.Ki], [float(Kx), float(Ki)], rtol=1e-12)
