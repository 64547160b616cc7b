"""AMB force law (Eq. 3.2) and its linearisation (Eq. 3.4-3.9).

References: Eq. 3.2 typed in with numpy below and its central finite differences (independent of
``rotorjax.amb``), and the published numbers Kx = 5508.1 N/m, Ki = 11.02 N/A (Table 5.2, every
listing) with Table 5.1's coil (N = 330, Ag = 3.22e-4 m^2, d = 2 mm, ib = 1 A).
"""

import math

import numpy as np
import pytest

import rotorjax
from rotorjax import AMBCoil, amb_force, linearise

KX_TABLE, KI_TABLE = 5508.1, 11.02  # Table 5.2 (printed to 5 and 4 digits)


def eq_3_2(x, i, N=330.0, Ag=3.22e-4, d=2e-3, IB=1.0, prefactor=0.25):
    """Eq. 3.2, F = c mu0 Ag N^2 [(IB + i)^2/(d - x)^2 - (IB - i)^2/(d + x)^2], numpy.

    ``prefactor`` c: 1 as printed; 1/4 for the horseshoe magnet whose flux crosses two gaps
    in series (the listings' Kx, Ki, Table 5.2)."""
    k = prefactor * 4e-7 * math.pi * Ag * N**2
    return k * ((IB + i) ** 2 / (d - x) ** 2 - (IB - i) ** 2 / (d + x) ** 2)


@pytest.mark.parametrize("convention,prefactor", [("listings", 0.25), ("eq3.2", 1.0)])
@pytest.mark.parametrize("coil", [dict(), dict(N=200.0, Ag=5e-4, d=1e-3, IB=2.5)])
def test_force_and_linearisation_vs_numpy_eq_3_2(coil, convention, prefactor):
    """Reference: Eq. 3.2 typed in (numpy) at off-centre points, and its central differences at
    the centre for Kx = dF/dx, Ki = dF/di (Eq. 3.4-3.9)."""
    c = AMBCoil(**coil, convention=convention)
    d = coil.get("d", 2e-3)
    for x, i in ((0.3 * d, 0.2), (-0.55 * d, -0.4), (0.1 * d, 0.0)):
        np.testing.assert_allclose(float(amb_force(c, x, i)), eq_3_2(x, i, **coil, prefactor=prefactor), rtol=1e-13)
    Kx, Ki = linearise(c)
    hx, hi = 1e-6 * d, 1e-6
    kx_fd = (eq_3_2(hx, 0.0, **coil, prefactor=prefactor) - eq_3_2(-hx, 0.0, **coil, prefactor=prefactor)) / (2 * hx)
    ki_fd = (eq_3_2(0.0, hi, **coil, prefactor=prefactor) - eq_3_2(0.0, -hi, **coil, prefactor=prefactor)) / (2 * hi)
    np.testing.assert_allclose(float(Kx), kx_fd, rtol=1e-8)
    np.testing.assert_allclose(float(Ki), ki_fd, rtol=1e-8)


def test_listing_values_and_factor_four():
    """Reference: Table 5.2's Kx = 5508.1 N/m, Ki = 11.02 N/A (to the printed digits), and Eq. 3.6/3.9
    as printed, four times those (the factor-4 question of rotorjax.amb)."""
    Kx, Ki = linearise(AMBCoil())
    assert abs(float(Kx) - KX_TABLE) < 0.05
    assert abs(float(Ki) - KI_TABLE) < 0.005
    Kx4, Ki4 = linearise(AMBCoil(convention="eq3.2"))
    assert abs(float(Kx4) - 4 * KX_TABLE) < 4 * 0.05
    assert abs(float(Ki4) - 4 * KI_TABLE) < 4 * 0.005


def test_force_is_odd_and_linear_near_centre():
    """Reference: the symmetry of Eq. 3.2 (F(-x, -i) = -F(x, i), two opposed magnets), its
    first-order Taylor expansion with Table 5.2's Kx, Ki (Eq. 3.10), and its closed form on the
    axis i = 0."""
    c = AMBCoil()
    x, i = 1e-6, 1e-3
    f = float(amb_force(c, x, i))
    assert abs(f - (KX_TABLE * x + KI_TABLE * i)) < 1e-3 * abs(f)
    assert float(amb_force(c, -x, -i)) == pytest.approx(-f, rel=1e-12)
    # on the axis i = 0 the law is F = Kx x / (1 - x^2/d^2)^2 exactly (closed form of Eq. 3.2)
    for x in (1e-6, 1e-5, 4e-4):
        np.testing.assert_allclose(float(amb_force(c, x, 0.0)), KX_TABLE * x / (1 - (x / 2e-3) ** 2) ** 2, rtol=1e-5)


@pytest.mark.parametrize("bad,message", [
    (dict(N=-1), "AMBCoil.N must be > 0"),
    (dict(d=0.0), "AMBCoil.d must be > 0"),
    (dict(Ag=float("nan")), "AMBCoil.Ag must be finite"),
    (dict(convention="x"), "AMBCoil.convention must be one of"),
])
def test_bad_coil(bad, message):
    """Input validation (no numerical reference): each bad field is named in the error."""
    with pytest.raises(ValueError, match=message):
        AMBCoil(**bad)


def test_jeffcott_defaults_are_table_5_2():
    """Reference: the Jeffcott plant's default AMB constants are Table 5.2's Kx = 5508.1 N/m and
    Ki = 11.02 N/A (the listings' jeff1.m), to the printed digits."""
    p = rotorjax.JeffcottPlant()
    assert abs(float(p.Kx) - KX_TABLE) < 0.05
    assert abs(float(p.Ki) - KI_TABLE) < 0.005
