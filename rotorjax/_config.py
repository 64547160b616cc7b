"""Numerical configuration: float64 is switched on when rotorjax is imported.

Displacements are micrometres and adaptation weights reach 1e9, so single
precision (error floor near 6e-6, see SOLVER_NOTES) is not good enough.
Importing :mod:`rotorjax` sets ``jax_enable_x64``; set the environment variable
``ROTORJAX_NO_X64=1`` to leave JAX's default alone (not recommended).
"""

import os

import jax

if os.environ.get("ROTORJAX_NO_X64", "") != "1":
    jax.config.update("jax_enable_x64", True)
