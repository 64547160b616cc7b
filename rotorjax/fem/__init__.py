"""Rotor finite-element builder: beams, disks, bearings, modal analysis.

DOF ordering: 4 per node, ``[x, y, rx, ry]`` (displacements in m, right-handed
small rotations about ``x`` and ``y`` in rad; shaft axis ``z``, spin ``Omega``
about ``+z``; slopes ``dx/dz = ry``, ``dy/dz = -rx``). Equations of motion
``M q'' + (C + Omega G) q' + K q = f``. See :mod:`rotorjax.fem._rotor`.
"""

from ._command import modes_command
from ._elements import (
    BEAM_THEORIES,
    check_beam,
    circular_section,
    cowper_shear_coefficient,
    planar_element_matrices,
)
from ._campbell import CampbellDiagram, CriticalSpeed, campbell, log_decrement
from ._modal import (
    ComplexModes,
    PlanarModes,
    complex_modes,
    free_free_modes,
    generalized_eigh,
    planar_modes,
    whirl_ratio,
)
from ._ross import from_ross
from ._sparse import lowest_modes, sparse_matrices, sparse_planar_matrices
from ._rotor import (DOF_NAMES, STEEL, Bearing, BearingTable, Disk, Material, Rotor, RotorMatrices, ShaftLayer,
                     ShaftSection, SupportNode)
from ._unbalance import rotor_unbalance_phasors, rotor_unbalance_response, speed_matrices
from ._amb_sensitivity import AMBLaw, ross_amb_laws, rotor_amb_sensitivity, rotor_sensitivity_margins
from ._ucs import BearingLine, UCSIntersection, UCSMap, bearing_nodes, ucs_critical_speeds, ucs_map
from ._level1 import Level1, api_cross_coupling, level1
from ._thesis_shaft import (
    THESIS_NODES,
    THESIS_TABLE_5_3_FLEXIBLE,
    ansys_node_index,
    thesis_shaft,
)
from ._toml import check_rotor_file, load_rotor, rotor_from_dict, rotor_to_dict, rotor_to_toml, save_rotor

__all__ = [
    "BearingLine",
    "Level1",
    "UCSIntersection",
    "UCSMap",
    "api_cross_coupling",
    "level1",
    "support_nodes",
    "ucs_critical_speeds",
    "ucs_map",
    "BEAM_THEORIES",
    "Bearing",
    "BearingTable",
    "CampbellDiagram",
    "ComplexModes",
    "CriticalSpeed",
    "DOF_NAMES",
    "Disk",
    "Material",
    "PlanarModes",
    "Rotor",
    "RotorMatrices",
    "STEEL",
    "ShaftLayer",
    "ShaftSection",
    "SupportNode",
    "THESIS_NODES",
    "THESIS_TABLE_5_3_FLEXIBLE",
    "ansys_node_index",
    "campbell",
    "check_beam",
    "circular_section",
    "complex_modes",
    "cowper_shear_coefficient",
    "free_free_modes",
    "from_ross",
    "generalized_eigh",
    "check_rotor_file",
    "load_rotor",
    "log_decrement",
    "lowest_modes",
    "modes_command",
    "planar_element_matrices",
    "planar_modes",
    "rotor_from_dict",
    "rotor_to_dict",
    "rotor_to_toml",
    "save_rotor",
    "sparse_matrices",
    "sparse_planar_matrices",
    "thesis_shaft",
    "whirl_ratio",
    "rotor_unbalance_phasors",
    "rotor_unbalance_response",
    "speed_matrices",
    "AMBLaw",
    "ross_amb_laws",
    "rotor_amb_sensitivity",
    "rotor_sensitivity_margins",
]
