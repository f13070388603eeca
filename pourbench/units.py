"""Units and clocks: the one place they are defined (no pourbench imports).

Sizes are in mm, angles in degrees, forces in lbf (the paper's sensor), volumes in mL.
"""

TRACKER_HZ = 60  #: the motion tracker's rate, and so a trial's time step
DT = 1.0 / 60.0  #: one step of a trial, s
FT_HZ = 1000  #: the force/torque sensor's rate (raw streams)
LAB_DT = 1e-3  #: the synthetic lab simulates demonstrations at the sensor's 1 kHz, s
G_MM = 9810.0  #: gravitational acceleration, mm/s^2
G_SI = G_MM / 1000.0  #: gravitational acceleration, m/s^2
N_PER_LBF = 4.4482216152605  #: newtons per pound-force
FT_NOISE_N = 0.004  #: the force/torque sensor's noise, N per axis per 1 kHz sample
#: beyond a full turn either way a cup's rotation is no pour any rig performs: a rollout that
#: goes there is invalid (the committed lstm rollouts' worst, -63 deg, stays a legal if bad pour)
PHYSICAL_LIMIT_DEG = 360.0

__all__ = ["TRACKER_HZ", "DT", "FT_HZ", "LAB_DT", "G_MM", "G_SI", "N_PER_LBF", "FT_NOISE_N", "PHYSICAL_LIMIT_DEG"]
