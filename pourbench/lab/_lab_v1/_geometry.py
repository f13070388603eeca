"""Geometry of an axisymmetric (frustum) cup tilted about its lip.

Lengths are millimetres, volumes cubic millimetres, angles degrees.

The retained volume of a cup tilted by ``theta`` is the part of its interior below the
horizontal plane through the lowest point of the rim (the lip).  For a frustum there is
no closed form once the plane cuts the bottom, so the volume is integrated over the
height as a stack of circular segments and tabulated once per cup
(:class:`CupTable`); cylinders also have the closed form of DESIGN section 4
(:func:`cylinder_retained_volume`), which the tests use as an independent check.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ... import _libm as libm

G_MM = 9810.0  # gravitational acceleration, mm/s^2

_N_Z = 1200
_THETA_STEP = 0.1  # degrees, resolution of the tabulated curves
_HEAD_PROBE_MM = 0.25


@dataclass(frozen=True)
class CupGeometry:
    """A frustum-shaped cup: bottom radius, rim radius and height (mm)."""

    r_bottom: float
    r_top: float
    height: float

    def radius(self, z):
        return self.r_bottom + (self.r_top - self.r_bottom) * np.asarray(z) / self.height

    @property
    def volume(self) -> float:
        """Full interior volume (mm^3)."""
        a, b, h = self.r_bottom, self.r_top, self.height
        return np.pi * h * (a * a + a * b + b * b) / 3.0


def _segment_area(r, c):
    """Area of the part of a disk of radius ``r`` with ``x >= c`` (broadcasting)."""
    u = np.clip(c / r, -1.0, 1.0)
    return r * r * (libm.arccos(u) - u * np.sqrt(1.0 - u * u))


def retained_volume(cup: CupGeometry, theta_deg, offset_mm=0.0):
    """Volume (mm^3) of the cup's interior below the level plane through the lip.

    Parameters
    ----------
    cup : CupGeometry
    theta_deg : array_like, shape (k,)
        Tilt of the cup axis from vertical, toward the lip.
    offset_mm : float
        Raise (positive) or lower the plane by this much along world vertical.

    Returns
    -------
    volume : ndarray, shape (k,)
    """
    th = np.radians(np.atleast_1d(np.asarray(theta_deg, dtype=float)))[:, None]
    # midpoint rule over height; the integrand is continuous, so error ~ 1/N^2
    z = (np.arange(_N_Z) + 0.5) * (cup.height / _N_Z)
    r = cup.radius(z)[None, :]
    sin_t = np.maximum(libm.sin(th), 1e-12)
    # plane:  -x sin(t) + z cos(t) <= c, through the lip (x = r_top, z = H)
    c = -cup.r_top * libm.sin(th) + cup.height * libm.cos(th) + offset_mm
    x_cut = (z[None, :] * libm.cos(th) - c) / sin_t
    area = _segment_area(r, x_cut)
    return area.sum(axis=1) * (cup.height / _N_Z)


def cylinder_retained_volume(radius: float, height: float, theta_deg):
    """Closed-form retained volume of a cylinder (DESIGN section 4)."""
    th = np.radians(np.atleast_1d(np.asarray(theta_deg, dtype=float)))
    R, H = float(radius), float(height)
    k = libm.tan(th)
    out = np.empty_like(th)
    upright = k <= H / (2 * R)
    out[upright] = np.pi * R * R * (H - R * k[upright])
    kk = k[~upright]
    with np.errstate(divide="ignore", invalid="ignore"):
        a = R - H / kk
        seg = (2.0 / 3.0) * libm.power(R * R - a * a, 1.5) - a * (R * R * libm.arccos(a / R) - a * np.sqrt(R * R - a * a))
    out[~upright] = np.where(th[~upright] >= np.pi / 2, 0.0, kk * seg)
    return out


class CupTable:
    """Tabulated retained volume ``V_max(theta)`` and level-surface area ``A_s(theta)``.

    Both are sampled every 0.1 degree on [0, 180] and linearly interpolated; angles
    below zero read as upright.
    """

    def __init__(self, cup: CupGeometry):
        self.cup = cup
        self.grid = np.arange(0.0, 180.0 + _THETA_STEP / 2, _THETA_STEP)
        v0 = retained_volume(cup, self.grid)
        v_lo = retained_volume(cup, self.grid, -_HEAD_PROBE_MM)
        v0[0] = cup.volume
        self.v_max = np.maximum.accumulate(v0[::-1])[::-1]  # monotone non-increasing
        # area of the level section at the lip: one-sided derivative of volume w.r.t. height
        a_s = (v0 - v_lo) / _HEAD_PROBE_MM
        a_s[0] = np.pi * cup.r_top**2
        self.surface_area = np.maximum(a_s, 1.0)

    def critical_angle(self, volume_mm3: float) -> float:
        """Smallest tilt (deg) at which ``volume_mm3`` reaches the lip."""
        idx = np.searchsorted(-self.v_max, -volume_mm3)
        idx = int(np.clip(idx, 1, self.grid.size - 1))
        v1, v2 = self.v_max[idx - 1], self.v_max[idx]
        frac = 0.0 if v1 == v2 else (v1 - volume_mm3) / (v1 - v2)
        return float(self.grid[idx - 1] + frac * _THETA_STEP)


@functools.lru_cache(maxsize=64)
def cup_table(r_bottom: float, r_top: float, height: float) -> CupTable:
    return CupTable(CupGeometry(float(r_bottom), float(r_top), float(height)))


class StackedTables:
    """Tables of several cups stacked for vectorised lookup over a batch of trials."""

    def __init__(self, tables: list[CupTable]):
        self.grid_step = _THETA_STEP
        self.n_grid = tables[0].grid.size
        self.v_max = np.stack([t.v_max for t in tables])
        self.surface_area = np.stack([t.surface_area for t in tables])

    def lookup(self, which: np.ndarray, theta_deg: np.ndarray):
        """Interpolated ``(V_max, A_s)`` for cup ``which[i]`` at ``theta_deg[i]``."""
        pos = np.clip(theta_deg, 0.0, 180.0) / self.grid_step
        i0 = np.minimum(pos.astype(np.intp), self.n_grid - 2)
        w = pos - i0
        v = self.v_max[which, i0] * (1 - w) + self.v_max[which, i0 + 1] * w
        a = self.surface_area[which, i0] * (1 - w) + self.surface_area[which, i0 + 1] * w
        return v, a


# Gauss-Legendre nodes on [0, 1] for the weir integral after u-substitution
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_U = 0.5 * (_GL_X + 1.0)
_GL_WU = 0.5 * _GL_W


def weir_flow(head_mm, rim_radius_mm, theta_deg, discharge_coeff):
    """Outflow (mm^3/s) over a round lip for a head ``h`` above the lip.

    ``Q = C_d * integral_0^h w(y) sqrt(2 g (h - y)) dy`` with ``w(y)`` the width of the
    tilted rim's opening at height ``y`` above the lip.  The substitution
    ``y = h (1 - u^2)`` removes the square-root singularity, so a 12-point
    Gauss-Legendre rule is exact to well below the physics' own accuracy.
    """
    h = np.maximum(np.asarray(head_mm, dtype=float), 0.0)
    R = np.asarray(rim_radius_mm, dtype=float)
    # a near-level rim would be an infinitely wide weir: keep it at least 5 degrees
    rise = 2.0 * R * np.maximum(libm.sin(np.radians(theta_deg)), libm.sin(np.radians(5.0)))
    y = h[..., None] * (1.0 - _GL_U**2)
    s = np.clip(2.0 * y / rise[..., None], 0.0, 2.0)  # y / (R sin) in [0, 2]
    width = 2.0 * R[..., None] * np.sqrt(np.maximum(0.0, 1.0 - (1.0 - s) ** 2))
    integral = 2.0 * libm.power(h, 1.5) * (width * _GL_U**2 * _GL_WU).sum(axis=-1)
    return discharge_coeff * np.sqrt(2.0 * G_MM) * integral
