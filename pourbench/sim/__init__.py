"""Physics of a pouring cup, the demonstrators, and environments for rollouts."""

from ._demonstrator import SUBJECTS, SubjectStyle, simulate_demonstrations
from ._env import Environment, PhysicsEnv
from ._geometry import (CupGeometry, CupTable, cup_table, cylinder_retained_volume, interior_volume_below,
                        opening_flow, retained_volume)
from ._materials import MATERIALS, Material
from ._physics import (HIDDEN_FIELDS, N_PER_LBF, PourParams, PourState, advance, sensor_force,
                       static_weight_lbf)

__all__ = [
    "CupGeometry", "CupTable", "cup_table", "cylinder_retained_volume", "retained_volume",
    "interior_volume_below", "opening_flow", "Material", "MATERIALS", "PourParams", "PourState",
    "advance", "sensor_force", "static_weight_lbf", "N_PER_LBF", "HIDDEN_FIELDS", "SubjectStyle",
    "SUBJECTS", "simulate_demonstrations", "Environment", "PhysicsEnv",
]
