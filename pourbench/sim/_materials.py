"""The materials of the synthetic lab: nominal properties and how a batch varies.

The nominal values are what a lab's protocol sheet states (and what ``rho`` in ``z``
carries); a *batch* (one bag of beans, one tray of ice, used for one lab session) has
its own true values, drawn from the ranges below.  Sources and arguments for the ranges
are in ``docs/design.md`` ("Hidden variation").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """A pourable material.

    ``stability_deg`` / ``repose_deg``: the surface's angle to the horizontal at which a
    granular material starts / stops flowing (0 for a liquid).  ``chunk_ml``: range of
    the discrete portions a chunky material leaves in (``None`` for continuous flow).
    The ``*_spread`` fields are the batch-to-batch variation: relative half-widths for
    density and discharge coefficient, degrees for the repose angle.
    """

    name: str
    rho: float  # density relative to water (bulk density for granular media), nominal
    discharge_coeff: float
    repose_deg: float = 0.0
    stability_deg: float = 0.0
    chunk_ml: tuple[float, float] | None = None
    rho_spread: float = 0.0
    discharge_spread: float = 0.0
    repose_spread_deg: float = 0.0

    @property
    def granular(self) -> bool:
        return self.stability_deg > 0.0


MATERIALS: dict[str, Material] = {
    # a sharp-crested weir's coefficient is ~0.6 (Rehbock); the lip factor of each cup
    # (see the lab) moves it; water itself does not vary between sessions
    "water": Material("water", rho=1.0, discharge_coeff=0.6),
    # dry beans: bulk density 0.70-0.80 g/mL between loose and tapped packing; repose
    # angle ~24 deg +- 3 between batches (moisture, size); the start angle exceeds it
    # by the angle of maximal stability's 4-7 deg
    "beans": Material("beans", rho=0.72, discharge_coeff=0.38, repose_deg=24.0, stability_deg=29.0,
                      rho_spread=0.07, discharge_spread=0.15, repose_spread_deg=3.0),
    # ice cubes: packing fraction 0.55-0.65 of ice's 0.917; cube sizes per tray
    "ice": Material("ice", rho=0.54, discharge_coeff=0.32, repose_deg=36.0, stability_deg=41.0,
                    chunk_ml=(8.0, 15.0), rho_spread=0.08, discharge_spread=0.15, repose_spread_deg=3.0),
}
