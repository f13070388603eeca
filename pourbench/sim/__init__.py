"""Physics of a pouring cup and environments for rollouts.

Modules depend one way: ``_geometry`` (cups, level tables, outflow) and ``_materials``
<- ``_kernels`` (the step compiled) <- ``_physics`` (state, integration, the sensed force) <- ``_env`` (environments for
rollouts).  The lab's demonstrators are in :mod:`pourbench.lab`; units in
:mod:`pourbench.units`.
"""

from ._env import Environment, PhysicsEnv
from ._geometry import (G_MM, CupGeometry, CupTable, cup_table, cylinder_retained_volume, interior_volume_below,
                        opening_flow, retained_volume)
from ._materials import MATERIALS, Material
from ._physics import (G_SI, HIDDEN_FIELDS, N_PER_LBF, REQUIRED_FIELDS, PourParams, PourState, advance,
                       advance_numpy, advance_substeps, sensor_force, sensor_force_numpy, static_weight_lbf)

__all__ = [
    # geometry and materials
    "CupGeometry", "CupTable", "cup_table", "cylinder_retained_volume", "retained_volume",
    "interior_volume_below", "opening_flow", "Material", "MATERIALS",
    # the physics
    "PourParams", "PourState", "advance", "advance_substeps", "sensor_force", "static_weight_lbf", "HIDDEN_FIELDS",
    "advance_numpy", "sensor_force_numpy",
    "REQUIRED_FIELDS", "N_PER_LBF", "G_SI", "G_MM",
    # environments
    "Environment", "PhysicsEnv",
]
