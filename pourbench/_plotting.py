"""Figures without pyplot: every plot in pourbench draws on a :class:`matplotlib.figure.Figure`
of its own, so importing or calling pourbench never picks a backend for the user's process
(no ``matplotlib.use``) and no figure is left open in pyplot's global state.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from ._utils import atomic_path


def figure(**kwargs):
    """A new :class:`~matplotlib.figure.Figure` (``figsize``, ``layout``, ...)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def subplots(nrows: int = 1, ncols: int = 1, figsize=None, **kwargs):
    """``(figure, axes)`` as :func:`matplotlib.pyplot.subplots` returns them."""
    fig = figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def colormap(name: str):
    import matplotlib

    return matplotlib.colormaps[name]


def save_png(fig, path: str | PathLike, dpi: int = 110, **kwargs) -> Path:
    """Write ``fig`` as a PNG atomically (its folder created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", **kwargs)
    return path
