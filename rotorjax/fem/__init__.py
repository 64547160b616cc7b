from ._elements import *  # noqa
from ._rotor import *  # noqa
from ._modal import *  # noqa
