"""The materials of the synthetic lab and their pouring behaviour."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """A pourable material.

    ``stability_deg`` / ``repose_deg``: the surface's angle to the horizontal at which a
    granular material starts / stops flowing (0 for a liquid).  ``chunk_ml``: range of
    the discrete portions a chunky material leaves in (``None`` for continuous flow).
    """

    name: str
    rho: float  # density relative to water (bulk density for granular media)
    discharge_coeff: float
    repose_deg: float = 0.0
    stability_deg: float = 0.0
    chunk_ml: tuple[float, float] | None = None

    @property
    def granular(self) -> bool:
        return self.stability_deg > 0.0


MATERIALS: dict[str, Material] = {
    "water": Material("water", rho=1.0, discharge_coeff=0.6),
    "beans": Material("beans", rho=0.72, discharge_coeff=0.38, repose_deg=24.0, stability_deg=29.0),
    "ice": Material("ice", rho=0.54, discharge_coeff=0.32, repose_deg=36.0, stability_deg=41.0, chunk_ml=(8.0, 15.0)),
}
