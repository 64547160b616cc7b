"""Sampled-data execution: the digital controller of the thesis' listings and of real AMBs.

Every ``h = 1 / fs`` s the controller samples the plant, computes its command and holds
it until the next sample (zero-order hold); between samples the plant runs in continuous
time. With ``x_k = x(k h)``, ``c_k`` the controller state and ``xm_k`` the measured state:

    u_k      = controller.output(t_k, c_k, xm_k)              (held over [t_k, t_k + h))
    x_{k+1}  = Phi x_k + Gamma u_{k-d} + Psi z_k              (exact for a linear plant)
    c_{k+1}  = c_k + h controller.rates(t_k, c_k, xm_k)       (Euler: Gp, Hp, observer)

(the last two lines' variants below: exact controller steps, the command from ``c_{k+1}``).

``Phi = e^{A h}``, ``Gamma = int_0^h e^{A s} ds B`` and ``Psi`` come from one matrix
exponential of the augmented ``[[A, B, F_s, F_c], [0, 0, 0, 0], [0, 0, 0, w], [0, 0, -w, 0]]``
per run (``d/dt [s; c] = [w c; -w s]`` generates ``z = [sin w t, cos w t]``, and the
imbalance forcing is ``F_s sin w t + F_c cos w t``, ``w`` the synchronous frequency): the
imbalance over a sample is integrated exactly, not by quadrature. ``d`` is the computation
delay in samples (default 0: the command computed from the sample at ``t_k`` acts at once).

The listings' discrete choices (options of :class:`Sampled`):

- ``velocity="difference"``: measured velocities are backward differences of the sampled
  positions, ``v_k = (q_k - q_{k-1}) / h`` (jeff1.m: ``q(3) = (q(1) - x_old)/dt``; the ODE
  itself integrates the true velocity); ``v_0 = 0``. ``"true"`` (default) measures them.
  The plant says which coordinates are positions and velocities
  (:meth:`rotorjax.plants.AbstractPlant.kinematic_pairs`).
- ``imbalance="held"``: the forcing held at its sample value ``f(t_k)`` over the sample
  (the listings' ``imbx(k)``) instead of integrated exactly.
- ``controller_step="euler"`` (default): Gp, Hp and the observer take Euler steps of the
  sample interval, the adaptation rate times ``dt`` as every listing applies it (jeff1.m
  ``Gp = Gp+(-ey*(ey')*dt*DG)``, ``Hp = Hp+(-eyy*(phid(:,k)')*dt*DH)``; flexhub10.m
  ``z = z+(dz*dt)``; Flex_Damp.m ``Gp = Gp+((-ey)*(ey')*dt*DG)``). ``"exact"``: the
  controller's law integrated exactly over the sample with the measurement held
  (:meth:`rotorjax.controllers.AbstractController.step`): the same for the plain Gp/Hp laws
  (their rates are constant with the measurement held), ``e^{F h}`` instead of ``I + F h``
  for the observer (its pole -4000 1/s maps to 0.45 instead of 0.2 at 5 kHz, and to 0.14
  instead of the marginal -1 at 2 kHz), exact leakage for sigma-modification.
- ``update_first=True``: the command of sample k uses the controller state already updated
  from that sample, ``u_k = output(c_{k+1}, xm_k)`` (jeff1.m updates Gp and Hp, then
  ``u=(Gp*ey)+(Hp*phid(:,k))``; Flex_Damp.m and flexhub10.m likewise). Default False: the
  command uses ``c_k``, the state before the update (a controller that computes its output
  first and updates its gains in the remaining time of the sample).
- The ``thesis_code`` presets already carry the listings' ``2 pi`` frequency factor;
  :meth:`Sampled.listings` gathers the listings' choices (difference velocities, held
  imbalance, Euler, update first), so ``thesis_code`` presets run the listings' scheme in
  meaning.

Hardware effects, all off by default: ``delay`` (samples), sensor quantisation of the
plant's displacement signals (``sensor_bits`` over ``+-sensor_range`` m), seeded Gaussian
sensor noise on them (``noise_std`` m; the same sequence for every member of a grid, from
``seed``), and
a limit on the commanded control current (``current_limit`` A per axis, the command
scaled down to it through :meth:`rotorjax.plants.AbstractPlant.control_current`). The
sensors measure the displacement signals ``d = Cd x``
(:meth:`rotorjax.plants.AbstractPlant.displacement_matrix`: the disk, shaft and rim positions;
the shaft's two sensor stations, not its modal coordinates); the controller sees
``xm = x + pinv(Cd) (d_measured - d)``, the least-norm state carrying exactly the sensor error
(for the Jeffcott rotor and the hub: the measured positions themselves).

A sampled loop that diverges is physics of the digital controller (the sample rate limits
how hard the adaptation can push), not a numerical failure: the plant propagation is exact.
A run that is not finite is ``nonfinite``. The metrics are streamed as in
:mod:`rotorjax.etd` (``fs`` must divide the 0.05 s bin into whole samples).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from . import _rows
from ._linalg import expm_fixed, mv
from ._solution import (AbstractIntegrator, Solution, StepCarry, checked_step, compiled_when_eager, fixed_step_solution,
                        fixed_steps, held)
from ._validate import check_positive
from .metrics import BIN, MetricsAccumulator

__all__ = ["Sampled", "discretise", "VELOCITIES", "IMBALANCES", "CONTROLLER_STEPS"]

VELOCITIES = ("true", "difference")
"""Choices of :attr:`Sampled.velocity`."""
IMBALANCES = ("exact", "held")
"""Choices of :attr:`Sampled.imbalance`."""
CONTROLLER_STEPS = ("euler", "exact")
"""Choices of :attr:`Sampled.controller_step`."""


class Sampled(AbstractIntegrator):
    """Settings of the sampled-data (digital controller) execution mode (module docstring).

    Parameters
    ----------
    fs : sample rate, Hz (default 5000, the listings'); ``fs * 0.05`` must be a whole number.
    velocity : ``"true"`` or ``"difference"`` (backward difference of sampled positions).
    imbalance : ``"exact"`` (integrated over the sample) or ``"held"`` (``f(t_k)`` held).
    controller_step : ``"euler"`` (the listings) or ``"exact"`` (the controller's law
        integrated over the sample with the measurement held).
    update_first : the command uses the controller state updated from the same sample.
    delay : computation delay, whole samples >= 0.
    sensor_bits : quantisation of the measured positions, bits (None: off).
    sensor_range : the quantiser's range ``+-sensor_range``, m (default 2e-3).
    noise_std : standard deviation of Gaussian sensor noise on the measured positions, m.
    seed : seed of the noise (the same sequence for every run with this seed).
    current_limit : bound on each axis' commanded control current, A (None: off).
    stop_at_clearance : freeze a run once a displacement reaches the clearance.
    allow_short : accept runs under the metrics' final second (:mod:`rotorjax.metrics`).
    """

    fs: float = eqx.field(static=True, default=5000.0)
    velocity: str = eqx.field(static=True, default="true")
    imbalance: str = eqx.field(static=True, default="exact")
    controller_step: str = eqx.field(static=True, default="euler")
    update_first: bool = eqx.field(static=True, default=False)
    delay: int = eqx.field(static=True, default=0)
    sensor_bits: int | None = eqx.field(static=True, default=None)
    sensor_range: float = eqx.field(static=True, default=2e-3)
    noise_std: float = eqx.field(static=True, default=0.0)
    seed: int = eqx.field(static=True, default=0)
    current_limit: float | None = eqx.field(static=True, default=None)
    stop_at_clearance: bool = eqx.field(static=True, default=True)
    allow_short: bool = eqx.field(static=True, default=False)

    batched: ClassVar[bool] = True

    def __check_init__(self):
        check_positive("Sampled.fs", self.fs)
        n = BIN * float(self.fs)
        if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
            raise ValueError(f"Sampled.fs must give a whole number of samples per {BIN} s (a multiple of "
                             f"{1 / BIN:g} Hz), got fs = {self.fs} Hz")
        if self.velocity not in VELOCITIES:
            raise ValueError(f"Sampled.velocity must be one of {', '.join(VELOCITIES)}, got {self.velocity!r}")
        if self.imbalance not in IMBALANCES:
            raise ValueError(f"Sampled.imbalance must be one of {', '.join(IMBALANCES)}, got {self.imbalance!r}")
        if self.controller_step not in CONTROLLER_STEPS:
            raise ValueError(f"Sampled.controller_step must be one of {', '.join(CONTROLLER_STEPS)}, "
                             f"got {self.controller_step!r}")
        if not isinstance(self.update_first, bool):
            raise ValueError(f"Sampled.update_first must be True or False, got {self.update_first!r}")
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise ValueError(f"Sampled.delay must be a whole number of samples >= 0, got {self.delay!r}")
        if self.sensor_bits is not None and (isinstance(self.sensor_bits, bool)
                                             or not isinstance(self.sensor_bits, int)
                                             or not 1 <= self.sensor_bits <= 52):
            raise ValueError(f"Sampled.sensor_bits must be an integer in 1..52, got {self.sensor_bits!r}")
        check_positive("Sampled.sensor_range", self.sensor_range)
        check_positive("Sampled.noise_std", self.noise_std, allow_zero=True)
        if self.current_limit is not None:
            check_positive("Sampled.current_limit", self.current_limit)

    @classmethod
    def listings(cls, fs: float = 5000.0, *, stop_at_clearance: bool = True, allow_short: bool = False) -> "Sampled":
        """The listings' scheme (jeff1.m, flexhub10.m, Flex_Damp.m) at ``fs`` Hz: backward-
        difference velocities, the imbalance held at ``imbx(k)``, Euler controller steps, the
        command from the updated gains (module docstring)."""
        return cls(fs=fs, velocity="difference", imbalance="held", controller_step="euler", update_first=True,
                   stop_at_clearance=stop_at_clearance, allow_short=allow_short)

    @property
    def h(self) -> float:
        """Sample interval ``1 / fs``, s."""
        return 1.0 / float(self.fs)

    @property
    def dt(self) -> float:
        """The sample interval, s (the interval of :attr:`Solution.outputs`; as ``ETDRK4.dt``)."""
        return self.h

    @property
    def samples_per_bin(self) -> int:
        return int(round(BIN * float(self.fs)))

    def run(self, loop, x0, t_end: float, save_series: bool = False, *, outputs=None,
            checkpoint: bool = False) -> Solution:
        """:func:`run` with these settings (``outputs``, ``checkpoint`` as there)."""
        return run(loop, x0, t_end, self, save_series, outputs=outputs, checkpoint=checkpoint)

    def describe(self) -> str:
        """``"sampled-data, fs ... Hz, ..."`` with every option that is not its default."""
        parts = [f"sampled-data (zero-order hold), fs {float(self.fs):g} Hz",
                 f"{self.velocity} velocities", f"imbalance {self.imbalance}",
                 f"{self.controller_step} controller steps"]
        if self.update_first:
            parts.append("command from the updated gains")
        if self.delay:
            parts.append(f"delay {self.delay} samples")
        if self.sensor_bits is not None:
            parts.append(f"{self.sensor_bits}-bit sensors over +-{self.sensor_range:g} m")
        if self.noise_std:
            parts.append(f"sensor noise {self.noise_std:g} m (seed {self.seed})")
        if self.current_limit is not None:
            parts.append(f"current limit {self.current_limit:g} A")
        return ", ".join(parts)


def discretise(plant, h: float):
    """Zero-order-hold discretisation of a linear plant over one sample of ``h`` s.

    Returns ``(Phi, Gamma, Psi, Gamma_f)``: ``Phi = e^{A h}`` (n, n), ``Gamma`` (n, m) the
    held input's effect, ``Psi`` (n, 2) the exact effect of the harmonic forcing over the
    sample per ``z_k = [sin w t_k, cos w t_k]``, ``Gamma_f = int_0^h e^{A s} ds`` (n, n) the
    effect of a forcing held at its sample value. Traceable (vmap over plants)."""
    A, B = plant.linearise()
    n, m = B.shape
    w = plant.synchronous_frequency
    safe_w = jnp.where(w > 0, w, 1.0)
    f_c = plant.forcing(jnp.zeros(()))                     # F_c = f(0)
    f_s = plant.forcing(jnp.where(w > 0, 0.5 * math.pi / safe_w, 0.0)) * jnp.where(w > 0, 1.0, 0.0)
    size = n + m + 2 + n
    M = jnp.zeros((size, size), dtype=A.dtype)
    M = M.at[:n, :n].set(A).at[:n, n:n + m].set(B)
    M = M.at[:n, n + m].set(f_s).at[:n, n + m + 1].set(f_c)
    M = M.at[n + m, n + m + 1].set(w).at[n + m + 1, n + m].set(-w)
    M = M.at[:n, n + m + 2:].set(jnp.eye(n, dtype=A.dtype))
    E = expm_fixed(M * h)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:n + m + 2], E[:n, n + m + 2:]


def run(loop, x0, t_end: float, settings: Sampled = Sampled(), save_series: bool = False, *,
        outputs=None, checkpoint: bool = False) -> Solution:
    """Run ``loop`` from ``x0`` over ``[0, t_end]`` as a sampled-data loop (module docstring).

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop` whose plant is linear (``plant.is_linear``).
    x0 : (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of the metrics' bin 0.05 s (static).
    settings : :class:`Sampled`.
    save_series : also return the displacements at every sample.
    outputs : optional ``outputs(t, x, c) -> pytree``, sampled after every sample into
        :attr:`Solution.outputs` (leading axis N + 1; held after a stop), as
        :func:`rotorjax.etd.run` (``loop`` already prepared).
    checkpoint : ``jax.checkpoint`` per 0.05 s bin (reverse mode stores O(bins)).

    ``ValueError`` (one line, before anything runs) where the results that grow with the samples
    (:func:`result_bytes`) would take more than :data:`rotorjax.sweep.RESULT_MEMORY_SHARE` of a CPU
    machine's memory, as a sweep is refused (:func:`rotorjax.sweep.check_result_memory`).

    Returns
    -------
    :class:`rotorjax.Solution` (``dt_suggested`` and ``step_error`` NaN: the propagation is
    exact; ``t_stop`` the gap crossing interpolated inside its sample, or ``t_end``). Pure and
    traceable (``jax.vmap`` over grids, ``jax.grad``).
    """
    n_samples = fixed_steps(t_end, x0, settings.h, settings.samples_per_bin, "in sampled mode")
    from .sweep import check_result_memory

    check_result_memory(result_bytes(loop, x0, n_samples, bool(save_series), outputs),
                        f"sampled mode: the results of {n_samples + 1} samples ({float(settings.fs):g} Hz over "
                        f"{float(t_end):g} s)", "use a lower sample rate or a shorter t_end")
    return _run(loop, x0, float(t_end), settings, bool(save_series), outputs, bool(checkpoint))


def result_bytes(loop, x0, n_samples: int, save_series: bool, outputs=None) -> int:
    """Bytes of the results of a sampled run of ``n_samples`` samples that grow with the samples:
    with ``save_series`` the displacements (signals of the plant), times and validity at every
    sample, and the ``outputs`` sampled at every sample, each twice (the bins' scan output and
    its concatenation). From shapes only (``jax.eval_shape`` of one output): nothing is run or
    allocated, traced arguments included."""
    shape = lambda a: jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a))  # noqa: E731
    x, c = jax.tree.map(shape, loop.initial_state(jnp.zeros(jnp.shape(x0), jnp.result_type(x0, float))))
    per_sample = 0
    if save_series:
        d = jax.eval_shape(loop.plant.displacements, x)
        per_sample += 2 * math.prod(d.shape) * d.dtype.itemsize + x.dtype.itemsize + 1
    if outputs is not None:
        t = jax.ShapeDtypeStruct((), x.dtype)
        out = jax.eval_shape(outputs, t, x, c)
        per_sample += 2 * sum(math.prod(a.shape) * a.dtype.itemsize for a in jax.tree.leaves(out))
    return int(n_samples + 1) * per_sample


@compiled_when_eager
def _run(loop, x0, t_end: float, settings: Sampled, save_series: bool, outputs, checkpoint: bool) -> Solution:
    """:func:`run` after its argument checks (compiled as a whole when called eagerly)."""
    h = settings.h
    spb = settings.samples_per_bin
    n_samples = int(round(float(t_end) / h))
    plant = loop.plant
    if not plant.is_linear:
        raise ValueError(f"sampled mode propagates the plant exactly and needs a linear plant; "
                         f"{type(plant).__name__} is not (is_linear is False)")
    if plant.period() is not None:
        raise ValueError(f"sampled mode propagates a time-invariant plant exactly; this "
                         f"{type(plant).__name__} has time-periodic coefficients (use the continuous mode)")
    loop = loop.prepared()
    plant, ctrl = loop.plant, loop.controller
    x, c = loop.initial_state(x0)
    Phi, Gamma, Psi, Gamma_f = discretise(plant, h)
    w = plant.synchronous_frequency
    pos, vel = plant.kinematic_pairs()
    pos, vel = jnp.asarray(pos, dtype=int), jnp.asarray(vel, dtype=int)
    difference = settings.velocity == "difference"
    if difference and pos.size == 0:
        raise ValueError(f"velocity='difference' needs the plant's position/velocity coordinates; "
                         f"{type(plant).__name__}.kinematic_pairs() gives none")
    quantum = None if settings.sensor_bits is None else 2.0 * settings.sensor_range / 2.0**settings.sensor_bits
    key = jax.random.PRNGKey(settings.seed)
    m = plant.n_inputs

    sensor_error = bool(settings.noise_std) or quantum is not None
    if sensor_error:
        Cd = plant.displacement_matrix()   # (k, n): the displacement signals the sensors measure
        to_state = jnp.linalg.pinv(Cd)     # (n, k): a sensor error as the least-norm state error

    def measure(k, x, q_prev):
        """The controller's view of x at sample k and the measured positions."""
        xm = x
        if sensor_error:
            d = Cd @ x
            dm = d
            if settings.noise_std:
                dm = dm + settings.noise_std * jax.random.normal(jax.random.fold_in(key, k), d.shape, dtype=x.dtype)
            if quantum is not None:
                dm = jnp.clip(jnp.round(dm / quantum) * quantum, -settings.sensor_range, settings.sensor_range)
            xm = x + to_state @ (dm - d)
        q = xm[pos]
        if difference:
            xm = xm.at[vel].set(jnp.where(k > 0, (q - q_prev) / h, 0.0))
        return xm, q

    def limit(u):
        if settings.current_limit is None:
            return u
        i = plant.control_current(u)
        safe = jnp.where(i != 0, i, 1.0)
        factor = jnp.where(jnp.abs(i) > settings.current_limit, settings.current_limit / jnp.abs(safe), 1.0)
        return u * factor

    disp0 = plant.displacements(x)
    acc0 = MetricsAccumulator.start(disp0, spb, h, w, plant.clearance)

    def advance(cr):
        t = cr.k.astype(x.dtype) * h
        xm, q = measure(cr.k, cr.x, cr.q_prev)
        if settings.controller_step == "exact":
            c1 = ctrl.step(t, cr.c, xm, plant, h)
        else:
            c1 = jax.tree.map(lambda a, r: a + h * r, cr.c, ctrl.rates(t, cr.c, xm, plant))
        u = limit(ctrl.output(t, c1 if settings.update_first else cr.c, xm, plant))
        if settings.delay:
            u_applied, ubuf1 = cr.ubuf[0], jnp.concatenate([cr.ubuf[1:], u[None]], axis=0)
        else:
            u_applied, ubuf1 = u, cr.ubuf
        if settings.imbalance == "exact":
            drive = mv(Psi, jnp.stack([jnp.sin(w * t), jnp.cos(w * t)]))
        else:
            drive = mv(Gamma_f, plant.forcing(t))
        x1 = mv(Phi, cr.x) + mv(Gamma, u_applied) + drive
        x1, c1, hit, frac, finite = checked_step(plant, settings.stop_at_clearance, cr.x, cr.c, x1, c1)
        active = ~cr.frozen
        take = active & finite
        cr1 = cr.advanced(take, x1, c1, hit, t + frac * h, active & ~finite, t + h, outputs)
        d1 = plant.displacements(cr1.x)
        cr1 = dataclasses.replace(cr1, q_prev=held(take, q, cr.q_prev), ubuf=held(take, ubuf1, cr.ubuf),
                                  acc=held(take, cr.acc.update(cr.k + 1, d1), cr.acc))
        return cr1, ((d1 if save_series else None), cr1.out)

    zero = jnp.zeros((), dtype=x.dtype)
    out0 = None if outputs is None else outputs(zero, x, c)
    carry0 = StepCarry.start(x, c, n_samples * h, out0, acc=acc0, q_prev=x[pos],
                             ubuf=jnp.zeros((settings.delay, m), dtype=x.dtype))

    def steps(cr):  # a batch whose runs are all frozen skips the bin (rotorjax._rows.scan)
        return _rows.scan(lambda cc, _: advance(cc), cr, None, length=spb, idle=lambda cc: cc.frozen, rows=False)

    if checkpoint:
        steps = jax.checkpoint(steps)

    def one_bin(cr, _):
        cr, ys = steps(cr)
        return dataclasses.replace(cr, acc=cr.acc.close_bin()), ys

    carry, (ds, outs) = jax.lax.scan(one_bin, carry0, None, length=n_samples // spb)
    metrics = carry.acc.finish(plant.clearance, allow_short=settings.allow_short, nonfinite=carry.bad,
                               step_unstable=False)
    nan = jnp.full((), jnp.nan, dtype=x.dtype)
    return fixed_step_solution(plant, carry, metrics, h, n_samples, disp0, ds, outs, out0, nan, nan)
