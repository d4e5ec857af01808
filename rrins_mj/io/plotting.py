"""Figures without pyplot: the package never changes the user's matplotlib backend.

Figures are built as :class:`matplotlib.figure.Figure` objects (which render to PNG with
matplotlib's Agg canvas whatever backend pyplot uses) and written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.io.files import PathArg, atomic_path, output_file

__all__ = [
    "FIGURE_FORMATS", "subplots", "figure_file", "save_figure", "decade_label",
]

#: The file formats :func:`save_figure` writes (by the file's suffix; none: PNG).
FIGURE_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                  "webp")

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None,
             layout: Literal["constrained", "compressed", "tight"] | None = None,
             **kw: Any) -> tuple[Figure, Any]:
    """A new ``(Figure, axes)`` like ``pyplot.subplots``, without touching pyplot's state.

    Parameters
    ----------
    nrows, ncols : int
    figsize : (float, float), optional
        Inches.
    layout : {"tight", "constrained", "compressed"}, optional
        Figure layout engine.
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``squeeze``,
        ``gridspec_kw``, ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or ndarray of Axes
        As ``Figure.subplots`` returns them (one Axes, or an array with ``squeeze``).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(nrows, ncols, **kw)


def figure_file(path: PathArg, *, option: str) -> Path:
    """Check a figure's output path before any work: writable (:func:`output_file`) and a
    suffix of :data:`FIGURE_FORMATS` (or none, for PNG).

    Raises
    ------
    ConfigurationError
        Naming ``option``, the suffix and the formats allowed.
    """
    file = output_file(path, option=option)
    fmt = file.suffix.lower().lstrip(".")
    if fmt and fmt not in FIGURE_FORMATS:
        raise ConfigurationError(f"{option} {file}: .{fmt} is not a figure format; give a "
                                 f"file ending in {', '.join('.' + f for f in FIGURE_FORMATS)}")
    return file


def save_figure(fig: Figure, path: PathArg, *, dpi: float = 110, **kw: Any) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix) atomically; returns the path."""
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=dpi, format=target.suffix.lstrip(".") or "png", **kw)
    return target


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def decade_label(value: float, _pos: int | None = None) -> str:
    """A decade tick label: "0", "1", "10", "10²", "−10⁵", "10⁻³" (other values as ``:g``).

    Unicode superscripts, not mathtext (mathtext labels cost most of a log figure's drawing
    time), and never "100000".
    """
    if value == 0:
        return "0"
    e = math.log10(abs(value))
    if abs(e - round(e)) > 1e-9:
        return f"{value:g}"
    n = int(round(e))
    sign = "−" if value < 0 else ""
    return sign + ("1" if n == 0 else "10" if n == 1 else "10" + str(n).translate(_SUPERSCRIPT))
