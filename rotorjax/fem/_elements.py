"""Planar beam element matrices (Euler-Bernoulli, Rayleigh, Timoshenko).

All element matrices here are *planar*: they describe bending in one plane
containing the shaft axis ``z``, with the element degrees of freedom ordered

    ``[w1, theta1, w2, theta2]``

where ``w`` is the lateral displacement (m) and ``theta`` the rotation (rad)
of the cross-section, positive in the sense of the slope ``dw/dz`` (without
shear deformation ``theta = dw/dz``; Timoshenko: ``dw/dz = theta + gamma``
with the shear strain ``gamma``). The lateral
(two-plane, 4 DOF per node) matrices of :mod:`rotorjax.fem._rotor` are
assembled from these planar blocks.

The Timoshenko element is the "interdependent interpolation" element
(cubic displacement, quadratic rotation, exact for a statically loaded
uniform Timoshenko beam), with the shear parameter

    ``Phi = 12 E I / (kappa G A L**2)``.

With ``Phi = 0`` it reduces to the classical Hermite-cubic element. All
functions use :mod:`jax.numpy`, so matrices are differentiable with respect to
the section and material parameters.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "BEAM_THEORIES",
    "check_beam",
    "circular_section",
    "cowper_shear_coefficient",
    "planar_element_matrices",
]

#: Accepted beam theories. ``"euler-bernoulli"``: no shear deformation, no
#: rotary inertia (and hence no distributed gyroscopic term of the shaft);
#: ``"rayleigh"``: rotary inertia and gyroscopics, no shear;
#: ``"timoshenko"``: shear deformation, rotary inertia and gyroscopics.
BEAM_THEORIES = ("euler-bernoulli", "rayleigh", "timoshenko")

_ALIASES = {
    "eb": "euler-bernoulli",
    "euler": "euler-bernoulli",
    "euler_bernoulli": "euler-bernoulli",
    "euler-bernoulli": "euler-bernoulli",
    "rayleigh": "rayleigh",
    "timoshenko": "timoshenko",
    "timo": "timoshenko",
}


def check_beam(beam: str) -> str:
    """Return the canonical name of a beam theory or raise ``ValueError``.

    Parameters
    ----------
    beam : str
        One of ``"euler-bernoulli"``, ``"rayleigh"``, ``"timoshenko"``
        (case-insensitive; ``"eb"`` and ``"euler_bernoulli"`` are accepted).
    """
    key = str(beam).strip().lower()
    if key not in _ALIASES:
        raise ValueError(
            f"beam must be one of {', '.join(BEAM_THEORIES)}, got {beam!r}"
        )
    return _ALIASES[key]


def circular_section(outer_diameter, inner_diameter=0.0):
    """Area and second moment of area of a (hollow) circular section.

    Parameters
    ----------
    outer_diameter, inner_diameter : float
        Diameters in m.

    Returns
    -------
    area : float
        Cross-section area, m^2.
    second_moment : float
        Diametral second moment of area ``I = pi (do^4 - di^4) / 64``, m^4.
        The polar moment is ``2 I``.
    """
    do = jnp.asarray(outer_diameter)
    di = jnp.asarray(inner_diameter)
    area = jnp.pi * (do**2 - di**2) / 4.0
    second_moment = jnp.pi * (do**4 - di**4) / 64.0
    return area, second_moment


def cowper_shear_coefficient(poisson, diameter_ratio=0.0):
    """Timoshenko shear coefficient of a hollow circular section (Cowper 1966).

    ``kappa = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2)``
    with ``m = inner / outer diameter``; a solid section gives
    ``6 (1 + nu) / (7 + 6 nu)``.

    Parameters
    ----------
    poisson : float
        Poisson's ratio ``nu = E / (2 G) - 1``.
    diameter_ratio : float
        ``inner_diameter / outer_diameter`` in ``[0, 1)``.
    """
    nu = jnp.asarray(poisson)
    m2 = jnp.asarray(diameter_ratio) ** 2
    a = (1.0 + m2) ** 2
    return 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)


def _mat(rows):
    """Stack a nested list of (broadcastable) entries into ``(..., 4, 4)``."""
    flat = jnp.broadcast_arrays(*[jnp.asarray(e, dtype=float) for r in rows for e in r])
    out = jnp.stack(flat, axis=-1)
    return out.reshape(out.shape[:-1] + (4, 4))


def _stiffness(L, EI, phi):
    L2 = L * L
    c = (EI / ((1.0 + phi) * L**3))[..., None, None]
    return c * _mat(
        [
            [12.0, 6.0 * L, -12.0, 6.0 * L],
            [6.0 * L, (4.0 + phi) * L2, -6.0 * L, (2.0 - phi) * L2],
            [-12.0, -6.0 * L, 12.0, -6.0 * L],
            [6.0 * L, (2.0 - phi) * L2, -6.0 * L, (4.0 + phi) * L2],
        ]
    )


def _translational_mass(L, rhoA, phi):
    p2 = phi * phi
    m1 = 13.0 / 35.0 + 7.0 * phi / 10.0 + p2 / 3.0
    m2 = (11.0 / 210.0 + 11.0 * phi / 120.0 + p2 / 24.0) * L
    m3 = 9.0 / 70.0 + 3.0 * phi / 10.0 + p2 / 6.0
    m4 = -(13.0 / 420.0 + 3.0 * phi / 40.0 + p2 / 24.0) * L
    m5 = (1.0 / 105.0 + phi / 60.0 + p2 / 120.0) * L * L
    m6 = -(1.0 / 140.0 + phi / 60.0 + p2 / 120.0) * L * L
    c = (rhoA * L / (1.0 + phi) ** 2)[..., None, None]
    return c * _mat(
        [
            [m1, m2, m3, m4],
            [m2, m5, -m4, m6],
            [m3, -m4, m1, -m2],
            [m4, m6, -m2, m5],
        ]
    )


def _rotational_integral(L, phi):
    """``int_0^L N_theta^T N_theta dz`` for the slope shape functions (1/m)."""
    p2 = phi * phi
    r1 = 6.0 / 5.0
    r2 = (1.0 / 10.0 - phi / 2.0) * L
    r3 = (2.0 / 15.0 + phi / 6.0 + p2 / 3.0) * L * L
    r4 = (-1.0 / 30.0 - phi / 6.0 + p2 / 6.0) * L * L
    c = (1.0 / (L * (1.0 + phi) ** 2))[..., None, None]
    return c * _mat(
        [
            [r1, r2, -r1, r2],
            [r2, r3, -r2, r4],
            [-r1, -r2, r1, -r2],
            [r2, r4, -r2, r3],
        ]
    )


def planar_element_matrices(
    length, E, G, rho, area, second_moment, shear_coefficient, beam="timoshenko"
):
    """Planar stiffness, mass and polar-rotary matrices of one beam element.

    All parameters may be arrays of a common shape ``(...)`` (one entry per
    element); the matrices then have shape ``(..., 4, 4)``.

    Parameters
    ----------
    length : float
        Element length ``L``, m.
    E, G : float
        Young's and shear modulus, Pa.
    rho : float
        Density, kg/m^3 (0 gives a massless beam).
    area : float
        Cross-section area ``A``, m^2.
    second_moment : float
        Diametral second moment of area ``I``, m^4 (polar moment ``2 I``).
    shear_coefficient : float
        Timoshenko shear coefficient ``kappa`` (used by ``"timoshenko"`` only).
    beam : str
        ``"euler-bernoulli"``, ``"rayleigh"`` or ``"timoshenko"``.

    Returns
    -------
    K : (..., 4, 4) array
        Bending stiffness, DOF ``[w1, theta1, w2, theta2]``.
    M : (..., 4, 4) array
        Consistent mass (translational, plus rotary inertia ``rho I`` unless
        Euler-Bernoulli).
    R : (..., 4, 4) array
        Polar rotary-inertia matrix ``int rho Ip N_theta^T N_theta dz`` with
        ``Ip = 2 I``; the element's gyroscopic matrix is built from it (zero
        for Euler-Bernoulli).
    """
    beam = check_beam(beam)
    L, E, G, rho, area, second_moment, shear_coefficient = jnp.broadcast_arrays(
        *(
            jnp.asarray(v, dtype=float)
            for v in (length, E, G, rho, area, second_moment, shear_coefficient)
        )
    )
    EI = E * second_moment
    if beam == "timoshenko":
        phi = 12.0 * EI / (shear_coefficient * G * area * L * L)
    else:
        phi = jnp.zeros_like(L)
    K = _stiffness(L, EI, phi)
    M = _translational_mass(L, rho * area, phi)
    if beam == "euler-bernoulli":
        R = jnp.zeros_like(M)
    else:
        rot = _rotational_integral(L, phi)
        c = (rho * second_moment)[..., None, None]
        M = M + c * rot
        R = 2.0 * c * rot
    return K, M, R
