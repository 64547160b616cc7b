"""Rotor/AMB plants: one module, one ``eqx.Module`` each."""

from ._base import AbstractPlant
from ._params import ParamSpec
from .jeffcott import JeffcottPlant

__all__ = ["AbstractPlant", "JeffcottPlant", "ParamSpec"]
