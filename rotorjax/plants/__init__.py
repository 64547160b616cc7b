"""Rotor/AMB plants: one module, one ``eqx.Module`` each."""

from ._base import AbstractPlant
from ._params import ParamSpec
from .flexhub import FlexHubPlant
from .flexshaft import FlexShaftPlant
from .jeffcott import JeffcottPlant

__all__ = ["AbstractPlant", "FlexHubPlant", "FlexShaftPlant", "JeffcottPlant", "ParamSpec"]
