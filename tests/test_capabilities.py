"""Every built-in plant and wrapper reports the capabilities it implements, and a capability it
reports does what it says: checked against closed forms (the eccentric mass's geometry, the
differential coil pair, the contact law on a two-state toy rotor), not against the code's own
numbers."""

import math
import pickle
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax as rj
from rotorjax.amb import coil_current_report
from rotorjax.plants._capabilities import CAPABILITIES
from rotorjax.plants._wrapper import AbstractPlantWrapper

IMB, STATIONS, COILS = rj.HasImbalance, rj.HasRetainerStations, rj.HasCoils
LEV, GUESS, PROFILE, TOUCH = rj.HasLevitationCommand, rj.HasStateGuess, rj.HasSpeedProfile, rj.HasTouchdownBearing
LOOP, NEG = rj.HasLevitationLoop, rj.HasNegativeStiffness

DECLARED = {  # what each built-in plant implements (its methods, read from its module)
    "JeffcottPlant": {IMB, STATIONS, COILS, LOOP, NEG},
    "FlexHubPlant": {IMB, STATIONS, COILS, LEV, GUESS, LOOP},
    "FlexShaftPlant": {IMB, STATIONS, COILS, LOOP},
}


class _Bare(rj.AbstractPlant):
    """A unit point mass on a unit spring in x and y, nothing else: state (x, y, x', y')."""

    omega: float = 10.0
    clearance: float = 1e-3
    n_states: ClassVar[int] = 4
    n_inputs: ClassVar[int] = 2
    displacement_labels: ClassVar[tuple[str, ...]] = ("x", "y")
    PARAMETER_LABEL: ClassVar[str] = "bare"
    PARAMETERS: ClassVar[tuple] = ()

    def free_dynamics(self, t, x, u):
        return jnp.concatenate([x[2:], -x[:2] + u])

    def forcing(self, t):
        return jnp.zeros(4)

    def displacements(self, x):
        return x[:2]

    @property
    def synchronous_frequency(self):
        return jnp.asarray(self.omega)

    def control_current(self, u):
        return u

    @property
    def bias_current(self):
        return jnp.asarray(1.0)

    def kinematic_pairs(self):
        return (0, 1), (2, 3)


class _WithStations(_Bare, rj.HasRetainerStations):
    """The bare mass with one station at (x, y): a force f (N) adds f / 1 kg to (x'', y'')."""

    def retainer_pairs(self):
        return ((0, 1),)

    def station_force_matrix(self):
        return jnp.zeros((4, 2)).at[2, 0].set(1.0).at[3, 1].set(1.0)

    def spin_sense(self):
        return 1.0


def _plants():
    """Every built-in model's plant under each of its static options, with an imbalance."""
    for name in rj.model_names():
        spec = rj.get_model(name)
        yield spec.make_plant(None, {"u": 1e-5})
        for option, values in spec.plant_cls.OPTIONS.items():
            for value in values[1:]:
                try:
                    yield spec.make_plant(None, {"u": 1e-5, option: value})
                except ValueError:  # an option that needs another (the hub's aniso_frame needs form=anisotropic)
                    yield spec.make_plant(None, {"u": 1e-5, option: value,
                                                 **{o: v[-1] for o, v in spec.plant_cls.OPTIONS.items() if o != option}})


def _wrapped(p):
    """``(wrapper, capabilities it adds)`` for each wrapper (and two nestings) around ``p``."""
    c_r = 0.5 * float(p.clearance)
    yield rj.Retainer(p, retainer_clearance=c_r, contact_stiffness=1e6), {TOUCH}
    yield rj.HarmonicForce(p, disturbance_force=0.3, disturbance_phase=0.4), set()
    if p.period() is None:
        yield rj.RunUp(p, rj.SpeedRamp(5.0, 30.0, 0.1, 0.5)), {PROFILE}
        yield rj.RunUp(rj.Retainer(p, retainer_clearance=c_r)), {TOUCH, PROFILE}
    yield rj.HarmonicForce(rj.Retainer(p, retainer_clearance=c_r)), {TOUCH}


def _cases():
    """``(plant, capabilities expected, the model's default plant)``: every plant and its wrappers."""
    seen = set()
    for p in _plants():
        first = type(p) not in seen
        seen.add(type(p))
        yield p, set(DECLARED[type(p).__name__]), first
        for w, added in _wrapped(p):
            yield w, set(DECLARED[type(p).__name__]) | added, first


def _innermost(p):
    while isinstance(p, AbstractPlantWrapper):
        p = p.plant
    return p


def _check_imbalance(p):
    """Eccentric mass e at angle theta: its force is -m e d^2/dt^2 (cos, sin)(theta + phase), so the
    share of theta'' at angle a is the share of theta'^2 at a - pi/2 (closed form); at constant
    speed ``forcing(t)`` is that force at theta = synchronous_frequency t, theta' = omega."""
    f = p.imbalance_forcing
    for a in (0.0, 0.8, 2.9):
        tangential = np.asarray(f(a, 0.0, 1.0)) - np.asarray(f(a, 0.0, 0.0))
        radial = np.asarray(f(a - math.pi / 2, 1.0, 0.0)) - np.asarray(f(a - math.pi / 2, 0.0, 0.0))
        assert np.abs(radial).max() > 0.0
        np.testing.assert_allclose(tangential, radial, rtol=1e-12, atol=1e-14 * np.abs(radial).max())
    for t in (0.0, 0.013, 0.71):
        if isinstance(p, PROFILE):
            q = p.profile
            expected = f(q.angle(t), q.speed(t), q.acceleration(t))
        else:
            expected = f(float(p.synchronous_frequency) * t, p.omega, 0.0)
        np.testing.assert_allclose(p.forcing(t), expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max())


def _check_stations(p):
    """Valid displacement-signal pairs; ``G`` adds to accelerations only (a force moves no position
    directly: the rows of the kinematic positions are zero)."""
    k = len(p.displacement_labels)
    pairs = p.retainer_pairs()
    assert pairs and all(len(q) == 2 and q[0] != q[1] and all(isinstance(i, int) and 0 <= i < k for i in q)
                         for q in pairs)
    G = np.asarray(p.station_force_matrix())
    assert G.shape == (p.n_states, k) and np.all(np.isfinite(G))
    pos, _ = p.kinematic_pairs()
    assert np.all(G[list(pos)] == 0.0)
    assert all(np.any(G[:, i] != 0.0) for q in pairs for i in q)
    assert p.spin_sense() in (1.0, -1.0)


def _check_coils(p):
    """Differential pairs ``IB + i``, ``IB - i``: at the centre with no command every coil carries
    the bias current; with a command the pair's sum stays 2 IB. The linear bearings have no coils."""
    x0, u0 = jnp.zeros(p.n_states), jnp.zeros(p.n_inputs)
    inner = _innermost(p)
    if isinstance(inner, (rj.JeffcottPlant, rj.FlexHubPlant)) and inner.bearing == "linear":
        with pytest.raises(ValueError, match="bearing='nonlinear'"):
            p.coil_currents(x0, u0)
        return
    i, sat = p.coil_currents(x0, u0)
    ib = float(p.bias_current)
    np.testing.assert_allclose(i, ib, rtol=1e-12)
    assert not np.any(sat)
    i, _ = p.coil_currents(x0, 1e-3 * jnp.ones(p.n_inputs))
    np.testing.assert_allclose(np.asarray(i)[0] + np.asarray(i)[1], 2.0 * ib, rtol=1e-12)


def _check_levitation(p):
    lev = np.asarray(p.levitation_command(jnp.zeros(p.n_states)))
    assert lev.shape == (p.n_inputs,) and np.all(lev == 0.0)


def _check_guess(p):
    """The hub's guess has the measured shaft position and velocity (C of Eq. 5.50) it was given."""
    C = rj.FlexHubPlant.measured_output_matrix()
    y = np.array([1e-4, -2e-4, 3e-3, 4e-3])
    guess = np.asarray(p.state_guess(y))
    assert guess.shape == (p.n_states,)
    np.testing.assert_allclose(C @ guess[:C.shape[1]], y)  # C reads the rotor's 8 states (the arms' follow)


def _check_profile(p):
    """The rotor angle is the profile's integral: its central difference is the profile's speed."""
    q, h = p.profile, 1e-5
    for t in (0.05, 0.3, 0.9):
        np.testing.assert_allclose(float(p.rotor_angle(t)), float(q.angle(t)), rtol=1e-14)
        rate = (float(p.rotor_angle(t + h)) - float(p.rotor_angle(t - h))) / (2 * h)
        np.testing.assert_allclose(rate, float(q.speed(t)), rtol=1e-8)


def _check_touchdown(p):
    """At the first station displaced radially by r > c_r: penetration r - c_r, force inwards."""
    pair = p.retainer_pairs()[0]
    c_r = float(p.retainer_clearance)
    d = np.zeros(len(p.displacement_labels))
    r = 1.5 * c_r
    d[pair[0]], d[pair[1]] = r * math.cos(0.6), r * math.sin(0.6)
    try:
        x = p.state_from_displacements(d)
    except ValueError:  # displacement signals not independently reachable (the shaft's sensors)
        return
    d_true = np.asarray(p.displacements(x))
    r_true = math.hypot(d_true[pair[0]], d_true[pair[1]])
    np.testing.assert_allclose(float(p.touchdown_penetration(x)), r_true - c_r, rtol=1e-9)
    f = np.asarray(p.contact(x)[0])
    assert f[pair[0]] * d_true[pair[0]] + f[pair[1]] * d_true[pair[1]] < 0.0


def _check_loop(p):
    """The levitation loop split at the controller closes to the plant's own linear part:
    ``A_P - B_P K_P == A`` (A of ``linearise``), with one label per row of ``K_P``."""
    A_P, B_P, K_P, labels = p.levitation_loop()
    A = np.asarray(p.linearise()[0])
    np.testing.assert_allclose(np.asarray(A_P) - np.asarray(B_P) @ np.asarray(K_P), A, rtol=1e-10,
                               atol=1e-10 * np.abs(A).max())
    assert len(labels) == np.asarray(K_P).shape[0] == np.asarray(B_P).shape[1]


def _check_negative_stiffness(p):
    """``i = -N x`` cancels the magnets' position stiffness: in the levitation loop's open-loop part
    ``A_P`` (built from the force law, Eq. 5.3/5.4), the direct stiffness of each bearing axis
    (the row its current drives, the column of its position) is ``B_P N`` there."""
    A_P, B_P = (np.asarray(a) for a in p.levitation_loop()[:2])
    N = np.asarray(p.negative_stiffness_current())
    assert N.shape == (B_P.shape[1], A_P.shape[0])
    for r in range(N.shape[0]):
        row, col = int(np.argmax(np.abs(B_P[:, r]))), int(np.argmax(np.abs(N[r])))
        assert abs(A_P[row, col]) > 0.0
        np.testing.assert_allclose((B_P @ N)[row, col], A_P[row, col], rtol=1e-12)


CHECKS = {LOOP: _check_loop, NEG: _check_negative_stiffness, IMB: _check_imbalance, STATIONS: _check_stations, COILS: _check_coils, LEV: _check_levitation,
          GUESS: _check_guess, PROFILE: _check_profile, TOUCH: _check_touchdown}


def _check_cases(behaviour):
    n = 0
    for p, expected, default in _cases():
        got = rj.capabilities(p)
        assert set(got) == expected, (repr(p)[:80], got)
        assert got == tuple(c for c in CAPABILITIES if c in expected)  # in the order of CAPABILITIES
        if behaviour(p, default):
            for c in got:
                CHECKS[c](p)
            n += 1
    return n


def _fast(p, default):
    """The default tier's share: each model's default plant and the wrappers of the Jeffcott rotor's."""
    return default and (not isinstance(p, AbstractPlantWrapper) or isinstance(_innermost(p), rj.JeffcottPlant))


def test_every_plant_and_wrapper_reports_its_capabilities():
    """Every case's capability set; the behaviour of the default tier's share (:func:`_fast`)."""
    assert _check_cases(_fast) >= 8


def test_every_wrapper_does_what_its_capabilities_say():
    """The behaviour of every other case: each static option, every wrapper (long tier)."""
    assert _check_cases(lambda p, default: not _fast(p, default)) >= 30


def test_a_plant_without_capabilities_and_the_wrappers_that_need_them():
    bare = _Bare()
    assert rj.capabilities(bare) == ()
    with pytest.raises(ValueError, match="has no retainer stations"):
        rj.Retainer(bare, retainer_clearance=1e-4)
    with pytest.raises(ValueError, match="has no retainer stations"):
        rj.HarmonicForce(bare)
    with pytest.raises(ValueError, match="no imbalance model"):
        rj.RunUp(bare)
    with pytest.raises(ValueError, match="no coil current model"):
        coil_current_report(rj.ClosedLoop(bare), jnp.zeros(4), 0.01, rj.ETDRK4(allow_short=True))
    with pytest.raises(ValueError, match="has no retainer"):
        rj.touchdown_report(rj.ClosedLoop(bare), jnp.zeros(4), 0.01, rj.ETDRK4(allow_short=True))
    w = rj.Retainer(_WithStations(), retainer_clearance=1e-4)
    assert rj.capabilities(w) == (STATIONS, TOUCH)
    with pytest.raises(ValueError, match="no imbalance model"):
        rj.RunUp(w)
    assert rj.capabilities(rj.HarmonicForce(_WithStations(), disturbance_force=1.0)) == (STATIONS,)


def test_retainer_on_the_toy_rotor_closed_form():
    """A 1 kg mass 2e-4 m out along x, ring c_r = 1e-4 m, k = 1e6 N/m, no damping or friction:
    F_n = k (r - c_r) = 100 N inwards, so x'' drops by 100 m/s^2 and nothing else changes."""
    inner = _WithStations()
    p = rj.Retainer(inner, retainer_clearance=1e-4, contact_stiffness=1e6)
    x = jnp.array([2e-4, 0.0, 0.0, 0.0])
    u = jnp.zeros(2)
    np.testing.assert_allclose(np.asarray(p.free_dynamics(0.0, x, u) - inner.free_dynamics(0.0, x, u)),
                               [0.0, 0.0, -100.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(float(p.touchdown_penetration(x)), 1e-4, rtol=1e-12)


def test_a_capability_left_unimplemented_cannot_be_built():
    class Claims(_Bare, rj.HasImbalance):
        pass

    with pytest.raises(TypeError):
        Claims()


def test_wrapper_class_per_capability_set():
    """The class made for a capability set is a subclass of the wrapper with its name, made once;
    it survives pickling, pytree round trips, ``eqx.tree_at`` and ``jit``; nothing is forwarded
    beyond the interface and the capabilities."""
    import equinox as eqx

    a = rj.Retainer(rj.JeffcottPlant(u=1e-5), retainer_clearance=1e-4)
    b = rj.Retainer(rj.JeffcottPlant(u=2e-5), retainer_clearance=2e-4)
    assert type(a) is type(b) and isinstance(a, rj.Retainer) and type(a).__name__ == "Retainer"
    assert type(a) is not type(rj.Retainer(rj.FlexHubPlant(), retainer_clearance=1e-4))
    assert repr(a).startswith("Retainer(")
    c = pickle.loads(pickle.dumps(a))
    assert type(c) is type(a) and bool(c == a)
    leaves, tree = jax.tree.flatten(a)
    assert type(jax.tree.unflatten(tree, leaves)) is type(a)
    moved = eqx.tree_at(lambda p: p.retainer_clearance, a, 3e-4)
    assert type(moved) is type(a) and float(moved.retainer_clearance) == 3e-4
    assert type(rj.set_params(rj.ClosedLoop(a), {"u": 4e-5}).plant) is type(a)
    out = jax.jit(lambda p: p.imbalance_forcing(0.3, 20.0, 1.0))(a)
    np.testing.assert_allclose(out, a.plant.imbalance_forcing(0.3, 20.0, 1.0), rtol=1e-14)
    with pytest.raises(AttributeError):
        a.coil_pair  # noqa: B018  (a model's own method is the wrapped plant's: a.plant.coil_pair)
