"""rotorjax: rotors on active magnetic bearings with Adaptive Disturbance Rejection, in JAX."""

from . import _config  # noqa: F401  (float64 on)

__version__ = "0.1.0"
