"""The differentiable run: :func:`rotorjax.etd.run` with per-sample displacements and currents."""

from __future__ import annotations

from .. import etd
from ._currents import control_current


def trajectory(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), checkpoint: bool = False):
    """Displacements and control currents of an ETDRK4 run, sampled at ``k dt``, k = 0..N, and its stop time.

    One run of the fixed-step integrator ``settings`` (:class:`rotorjax.ETDRK4`: the step loop
    of every fixed-step run, its stop at the clearance, step guard and non-finite freeze
    included; or :class:`rotorjax.Sampled`, the sampled-data loop) with ``outputs`` sampling the
    displacement signals and the control current of each axis; outputs are held after a
    stop. Reverse-mode differentiable.

    Parameters
    ----------
    loop, x0 : closed loop and (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of 0.05 s (static). settings : :class:`rotorjax.ETDRK4` or
        :class:`rotorjax.Sampled` (samples at its ``dt``).
    checkpoint : wrap each 0.05 s block in ``jax.checkpoint`` (memory O(blocks) instead of O(steps)).

    Returns
    -------
    ``(displacements (N + 1, k) m, currents (N + 1, m) A, t_stop s)``; ``t_stop`` is the
    time the run reached the clearance, interpolated inside the crossing step
    (differentiable), or ``t_end`` for a run that did not.
    """
    prepared = loop.prepared()
    plant = prepared.plant

    def outputs(t, x, c):
        return plant.displacements(x), control_current(plant, prepared.controller.output(t, c, x, plant))

    sol = settings.run(loop, x0, t_end, outputs=outputs, checkpoint=checkpoint)
    disp, cur = sol.outputs
    return disp, cur, sol.t_stop
