"""Figures drawn without a screen and written atomically: the one place the project makes and saves one.

The figures use matplotlib's object API (`matplotlib.figure.Figure`), not pyplot: no backend is
chosen, no global state is kept between figures and none needs closing, so a user's own pyplot
session (a notebook's interactive backend) is left as it was.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .atomic import atomic_path


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None, **kwargs):
    """A new figure and its axes, as ``matplotlib.pyplot.subplots`` gives them.

    Parameters
    ----------
    nrows, ncols : int
        The grid of axes.
    figsize : (float, float), optional
        Width and height [inch].
    **kwargs
        `matplotlib.figure.Figure.subplots`'s (``sharex``, ``squeeze``, ``gridspec_kw``, ...).

    Returns
    -------
    figure : matplotlib.figure.Figure
    axes : Axes or array of Axes
    """
    figure = Figure(figsize=figsize)
    return figure, figure.subplots(nrows, ncols, **kwargs)


def save(figure: Figure, path: str | Path, dpi: float = 100) -> Path:
    """Write `figure` to `path` (its suffix gives the format) atomically; returns `path`."""
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi)
    return Path(path)
