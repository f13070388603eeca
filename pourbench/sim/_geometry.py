"""Geometry and hydraulics of an axisymmetric (frustum) cup tilted about its lip.

Lengths are millimetres, volumes cubic millimetres, angles degrees.  ``theta`` is the
tilt of the cup axis from vertical, toward the lip (the lowest point of the rim), on
``[0, 180]``.

Two questions are answered here, for any tilt:

* *Where is the free surface?*  :func:`interior_volume_below` integrates the volume of
  the cup's interior below a level plane (a stack of circular segments over the cup's
  height).  :class:`CupTable` tabulates it once per cup as the surface height over the
  lip, ``level(theta, V)``, by inverting ``V(theta, level)`` column by column; a positive
  level is the head that drives the outflow.  (Lab v1 divided the excess volume by the
  surface area instead, which blows up once the retained volume reaches zero.)
* *How fast does it leave?*  :func:`opening_flow` integrates Torricelli's
  ``sqrt(2 g depth)`` over the part of the rim's disk that lies below the surface, which
  is the weir formula while the surface cuts the opening and the orifice formula once it
  covers it, with one quadrature accurate in both (see its docstring).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .. import _libm as libm
from ..units import G_MM


THETA_STEP = 1.0  # degrees between table columns
_N_SLICES = 200  # slices over the cup's height in the volume integral
_N_LEVELS = 128  # plane heights per column before inversion
_N_FRACTIONS = 256  # volume fractions per column of the inverted table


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

    def corner_heights(self, theta_deg) -> np.ndarray:
        """World heights above the lip of the four corners of the cup's section, (k, 4)."""
        th = np.radians(np.atleast_1d(np.asarray(theta_deg, float)))[:, None]
        x = np.array([self.r_bottom, -self.r_bottom, self.r_top, -self.r_top])
        z = np.array([0.0, 0.0, self.height, self.height])
        lip = -self.r_top * libm.sin(th) + self.height * libm.cos(th)
        return -x * libm.sin(th) + z * libm.cos(th) - lip


def segment_area(r, c):
    """Area of the part of a disk of radius ``r`` with ``x >= c`` (broadcasting)."""
    u = np.clip(c / r, -1.0, 1.0)
    return r * r * (libm.arccos(u) - u * np.sqrt(1.0 - u * u))


def interior_volume_below(cup: CupGeometry, theta_deg, level_mm=0.0):
    """Volume (mm^3) of the cup's interior below the level plane ``level_mm`` above the lip.

    Parameters
    ----------
    cup : CupGeometry
    theta_deg : array_like, shape (k,)
    level_mm : float or array_like broadcasting against ``(k,)``

    Returns
    -------
    volume : ndarray, shape (k,)
    """
    th = np.radians(np.atleast_1d(np.asarray(theta_deg, dtype=float)))[:, None]
    level = np.atleast_1d(np.asarray(level_mm, dtype=float))
    level = np.broadcast_to(level, (th.shape[0],))[:, None]
    # midpoint rule over height; the integrand is continuous, so the error is ~1/N^2
    z = (np.arange(_N_SLICES) + 0.5) * (cup.height / _N_SLICES)
    r = cup.radius(z)[None, :]
    sin_t = np.maximum(libm.sin(th), 1e-12)
    # the plane  -x sin(t) + z cos(t) = c  passes ``level`` above the lip (x = r_top, z = H)
    c = -cup.r_top * libm.sin(th) + cup.height * libm.cos(th) + level
    x_cut = (z[None, :] * libm.cos(th) - c) / sin_t
    return segment_area(r, x_cut).sum(axis=1) * (cup.height / _N_SLICES)


def retained_volume(cup: CupGeometry, theta_deg):
    """The most a cup tilted by ``theta_deg`` holds: its interior below the lip's level."""
    return interior_volume_below(cup, theta_deg, 0.0)


def cylinder_retained_volume(radius: float, height: float, theta_deg):
    """Closed-form retained volume of a cylinder, an independent check of the integral.

    Upright enough that the surface meets the bottom nowhere, it is a cylinder of height
    ``H - R tan(theta)``; past that the liquid is a cylindrical wedge; from 90 deg on the
    whole cup lies above the lip and holds nothing.
    """
    th = np.radians(np.atleast_1d(np.asarray(theta_deg, dtype=float)))
    R, H = float(radius), float(height)
    out = np.zeros_like(th)
    below = th < np.pi / 2
    k = libm.tan(th[below])
    upright = k <= H / (2 * R)
    vol = np.empty_like(k)
    vol[upright] = np.pi * R * R * (H - R * k[upright])
    kk = k[~upright]
    a = R - H / kk
    seg = (2.0 / 3.0) * libm.power(R * R - a * a, 1.5) - a * (R * R * libm.arccos(a / R) - a * np.sqrt(R * R - a * a))
    vol[~upright] = kk * seg
    out[below] = vol
    return out


class CupTable:
    """The free surface of any volume in a cup at any tilt, tabulated once per cup.

    ``level[i, j]`` is the height (mm) of the level surface above the lip when the cup,
    tilted by ``grid[i]`` degrees, holds the volume fraction ``fractions[j]`` of its
    interior; fractions are spaced evenly in ``sqrt(V / V_full)`` so that the small
    volumes left at high tilt are resolved as finely as a full cup.
    """

    def __init__(self, cup: CupGeometry):
        self.cup = cup
        self.grid = np.arange(0.0, 180.0 + THETA_STEP / 2, THETA_STEP)
        self.fractions = np.linspace(0.0, 1.0, _N_FRACTIONS) ** 2
        full = cup.volume
        corners = cup.corner_heights(self.grid)
        lo, hi = corners.min(axis=1), corners.max(axis=1)
        s = np.linspace(0.0, 1.0, _N_LEVELS)
        levels = lo[:, None] + (hi - lo)[:, None] * s[None, :]  # (n_theta, n_levels)
        vols = interior_volume_below(cup, np.repeat(self.grid, _N_LEVELS), levels.ravel())
        vols = np.maximum.accumulate(vols.reshape(levels.shape), axis=1)  # monotone in level
        vols[:, 0], vols[:, -1] = 0.0, full
        self.level = np.empty((self.grid.size, _N_FRACTIONS))
        for i in range(self.grid.size):
            # a column is flat where the plane is outside the cup; np.interp wants a strictly
            # increasing abscissa, so keep each volume's first level
            v, keep = np.unique(vols[i], return_index=True)
            self.level[i] = np.interp(self.fractions * full, v, levels[i, keep])
        self.retained = np.minimum.accumulate(retained_volume(cup, self.grid))
        self.retained[0] = full

    def surface_level(self, theta_deg, volume_mm3):
        """Height (mm) of the surface above the lip for ``volume_mm3`` at ``theta_deg``."""
        if not hasattr(self, "_alone"):
            self._alone = StackedTables([self])
        return self._alone.surface_level(np.zeros(np.size(theta_deg), np.intp),
                                         np.atleast_1d(theta_deg), np.atleast_1d(volume_mm3))

    def critical_angle(self, volume_mm3: float) -> float:
        """Smallest tilt (deg) at which ``volume_mm3`` reaches the lip (level = 0)."""
        lv = self.surface_level(self.grid, np.full(self.grid.size, float(volume_mm3)))
        above = np.flatnonzero(lv > 0)
        if above.size == 0:
            return 180.0
        k = int(above[0])
        if k == 0:
            return 0.0
        l0, l1 = lv[k - 1], lv[k]
        return float(self.grid[k - 1] + THETA_STEP * (-l0) / (l1 - l0))


@functools.lru_cache(maxsize=64)
def cup_table(r_bottom: float, r_top: float, height: float) -> CupTable:
    return CupTable(CupGeometry(float(r_bottom), float(r_top), float(height)))


class StackedTables:
    """Tables of several cups stacked for vectorised lookup over a batch of trials."""

    def __init__(self, tables: list[CupTable]):
        self.level = np.stack([t.level for t in tables])
        self.full = np.array([t.cup.volume for t in tables])
        self.retained_table = np.stack([t.retained for t in tables])
        self.n_theta = tables[0].grid.size
        self.n_frac = tables[0].fractions.size

    def surface_level(self, which: np.ndarray, theta_deg: np.ndarray, volume_mm3: np.ndarray):
        """Bilinearly interpolated surface level (mm above the lip) for each trial."""
        pos = np.minimum(np.maximum(theta_deg, 0.0), 180.0) / THETA_STEP
        i0 = np.minimum(pos.astype(np.intp), self.n_theta - 2)
        wi = pos - i0
        q = np.sqrt(np.minimum(np.maximum(volume_mm3 / self.full[which], 0.0), 1.0)) * (self.n_frac - 1)
        j0 = np.minimum(q.astype(np.intp), self.n_frac - 2)
        wj = q - j0
        L = self.level
        top = L[which, i0, j0] * (1 - wj) + L[which, i0, j0 + 1] * wj
        bot = L[which, i0 + 1, j0] * (1 - wj) + L[which, i0 + 1, j0 + 1] * wj
        return top * (1 - wi) + bot * wi

    def retained(self, which: np.ndarray, theta_deg: np.ndarray):
        """Linearly interpolated retained volume (mm^3) of each trial's cup."""
        pos = np.minimum(np.maximum(theta_deg, 0.0), 180.0) / THETA_STEP
        i0 = np.minimum(pos.astype(np.intp), self.n_theta - 2)
        w = pos - i0
        return self.retained_table[which, i0] * (1 - w) + self.retained_table[which, i0 + 1] * w


# Gauss-Chebyshev nodes of the second kind: exact for sqrt(1 - x^2) times a polynomial
_N_NODES = 16
_K = np.arange(1, _N_NODES + 1)
_CHEB_X = libm.cos(_K * np.pi / (_N_NODES + 1))
_CHEB_W = np.pi / (_N_NODES + 1) * libm.sin(_K * np.pi / (_N_NODES + 1)) ** 2


def opening_flow(head_mm, rim_radius_mm, theta_deg):
    """Ideal outflow through the rim of a tilted cup with the surface ``head_mm`` above the lip.

    The opening is the rim's disk; a point ``u`` up its steepest line from the lip lies
    ``u sin(theta)`` above the lip and ``head - u sin(theta)`` below the surface, where the
    fluid leaves at Torricelli's ``sqrt(2 g depth)``.  Integrated over the submerged part
    of the disk (chord width ``2 sqrt(u (2R - u))``) this is the weir formula while the
    surface cuts the opening (``head < 2 R sin(theta)``) and the orifice formula once it
    covers it.  Below 90 deg the liquid cannot leave upward through the rim plane and
    pours over the lip horizontally, so only the area's vertical projection counts (the
    classical weir); from 90 deg on the jet leaves along the opening's normal and the
    whole area counts -- the two agree at 90 deg.

    Both regimes have square-root end points (the chord's width at the lip, the depth at
    the surface or the width at the far rim); after ``u = u_max (1 + x) / 2`` the
    integrand is ``sqrt(1 - x^2)`` times a smooth factor, which Gauss-Chebyshev
    quadrature of the second kind integrates to ~1e-4 relative at 24 nodes everywhere,
    the regime change included (tested against adaptive quadrature).

    Parameters
    ----------
    head_mm, rim_radius_mm, theta_deg : array_like, broadcasting to shape (n,)

    Returns
    -------
    q : ndarray, shape (n,)
        Ideal volume flow (mm^3/s): multiply by the discharge coefficient.
    jet_speed : ndarray, shape (n,)
        Momentum-weighted exit speed (mm/s): ``integral v^2 dA / integral v dA``.
    """
    h = np.maximum(np.asarray(head_mm, dtype=float), 0.0)
    R = np.asarray(rim_radius_mm, dtype=float)
    th = np.asarray(theta_deg, dtype=float)
    h, R, th = np.broadcast_arrays(h, R, th)
    s = np.maximum(libm.sin(np.radians(th)), 1e-9)
    projection = np.where(th < 90.0, s, 1.0)
    weir = h < 2.0 * R * s
    u_max = np.where(weir, h / s, 2.0 * R)[..., None]
    u = 0.5 * u_max * (1.0 + _CHEB_X)
    Rb, sb, hb = R[..., None], s[..., None], h[..., None]
    depth = np.maximum(hb - u * sb, 0.0)
    # the smooth factor f(u) = w(u) depth^p / sqrt(u (u_max - u)), per regime
    width_rest = 2.0 * np.sqrt(np.maximum(2.0 * Rb - u, 0.0))
    rest = np.maximum(u_max - u, 0.0)
    f_half = np.where(weir[..., None], width_rest * np.sqrt(sb), 2.0 * np.sqrt(depth))
    f_one = np.where(weir[..., None], width_rest * sb * np.sqrt(rest), 2.0 * depth)
    scale = (0.5 * u_max[..., 0]) ** 2
    i_half = scale * (f_half * _CHEB_W).sum(axis=-1)
    i_one = scale * (f_one * _CHEB_W).sum(axis=-1)
    root_2g = np.sqrt(2.0 * G_MM)
    q = projection * root_2g * i_half
    with np.errstate(invalid="ignore", divide="ignore"):
        jet = np.where(i_half > 0, root_2g * i_one / np.where(i_half > 0, i_half, 1.0), 0.0)
    return q, jet
