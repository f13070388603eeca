"""The synthetic lab as it was before lab v2, frozen so that ``--lab v1`` reproduces it.

Do not edit these modules: they regenerate the v1 default dataset bit for bit (content
hash ``74357d82fa52e2cb``), bugs included -- its flow freezes past ~86 deg of effective
tilt, ice chunks leave in one step, the jet's speed is a constant and the demonstrators
read the exact outflow (see ``docs/design.md``, "Lab versions").  One change since: their
transcendental functions go through :mod:`pourbench._libm`, the C library's on every CPU
(the values numpy gave on AVX2 CPUs, so the draw is unchanged there; on AVX-512 CPUs numpy
drew another).  They exist for
comparison only; every other part of pourbench uses the current lab (``pourbench.sim``).
"""

from ._synthetic import simulate_lab

__all__ = ["simulate_lab"]
