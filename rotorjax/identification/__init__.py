"""Identification of model parameters from measured displacement records.

Model
-----
A record ``r`` is a run of the rotor at the constant speed ``Omega_r`` (rad/s), sampled at the
times ``t_rk`` (s, ``t = 0`` the start of the run) in the model's ``k`` displacement signals
``y_rk`` (m; the names ``rotorjax params MODEL`` lists). The forward model of a record is the
closed loop of :func:`rotorjax.simulate` at ``omega = Omega_r``: the plant with its own levitation
loop (the Jeffcott rotor's PD bearing, Eq. 5.3-5.7) and no controller, or a loop the user gives
(e.g. with ADR), integrated by diffrax (Tsit5, PID steps, rtol 1e-8, atol 1e-12 m) from the
state ``x0_r`` at ``t = 0`` and saved at the record's own times (``SaveAt(ts=t_r)``); the runs
are not stopped at the clearance. ``d(t; theta, Omega_r, x0_r)`` are its displacement signals.

Residual and fit
----------------
The residual of all records at once, ``n`` entries (every sample of every signal of every
record; the records are vmapped, padded to the longest),

    e_rkj(theta) = d_j(t_rk; theta, Omega_r, x0_r) - y_rkj,        RSS = sum e^2,

is minimised over the fitted coordinates ``theta`` by optimistix (Levenberg-Marquardt by
default, or Gauss-Newton), the Jacobian by forward-mode differentiation through the solve
(``diffrax.ForwardMode``). A parameter whose table constraint is positive or non-negative is
fitted in log scale, ``value = exp(theta)`` (a relative step, and the value stays positive; it
must start > 0); any other (a controller's, or a signed gain) linearly, ``value = start +
|start| theta``. Unknown initial displacements are fitted too: per record, the state at rest
(velocities zero) with the displacements ``y_r0 + s_y theta`` (``s_y`` the records' rms), from the
record's first sample; known ones come as ``x0``.

Covariance
----------
With ``J`` the Jacobian of ``e`` at the estimate (n x p, p the fitted coordinates) and
``s^2 = RSS / (n - p)``, the Gauss-Newton covariance is ``s^2 (J^T J)^-1``, mapped to each
parameter's unit by ``dvalue/dtheta`` (the value for log scale); the standard errors are the
square roots of its diagonal and the correlation ``cov_ij / (se_i se_j)``. They assume
independent Gaussian noise of one variance on every sample, and the linearisation at the
estimate; the 95 % interval is ``estimate +- 1.96 se``. The residual rms is ``sqrt(RSS / n)``, m.

Identifiability
---------------
The singular values ``sigma_1 >= ... >= sigma_p`` of ``J`` (in the fitted coordinates: relative
changes for log-scale parameters) give the rank (``sigma_i > rank_tol sigma_1``, default
``1e-6``) and the condition number ``sigma_1 / sigma_p``. Each right singular vector with
``sigma_i <= rank_tol sigma_1`` is a direction the records do not determine (two parameters that
enter only as a product or a sum, a parameter the records do not feel) and is reported, named by
coordinate. ``J^T J`` is then singular: the covariance is taken over the identifiable subspace
(pseudo-inverse), and a parameter with a component above 1e-3 in an unidentifiable direction has
no standard error (None): its variance is unbounded.
"""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "_fit": ("IdentificationResult", "identify"),
    "_records": ("Records", "load_records", "records_from_columns", "write_records_csv"),
    "_plot": ("plot_residuals",),
})
