"""Numbers in printed tables: enough significant digits, never truncated, one width."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import numpy as np

__all__ = [
    "sig", "duration", "plain",
]


def sig(x: SupportsFloat | None, digits: int = 3, *, signed: bool = False,
        missing: str = "-") -> str:
    """``x`` with at least ``digits`` significant digits.

    Fixed notation for ``1e-3 <= |x| < 1e6`` (``+0.362``, ``101.96``, ``-1250``), scientific
    otherwise (``2.53e-05``); None and non-finite values as ``missing`` / ``inf`` / ``nan``.

    Parameters
    ----------
    x : float or None
    digits : int
        Significant digits shown (at least; integers keep all theirs).
    signed : bool
        Always show the sign.
    missing : str
        Text for None.
    """
    if x is None:
        return missing
    x = float(x)
    plus = "+" if signed else ""
    if not math.isfinite(x):
        return "nan" if math.isnan(x) else ("+inf" if signed and x > 0 else
                                             "inf" if x > 0 else "-inf")
    if x == 0.0:
        return f"{0.0:{plus}.{max(digits - 1, 0)}f}"
    x = float(f"{x:.{max(digits - 1, 0)}e}")           # round first: 0.00999999 -> 0.0100
    mag = math.floor(math.log10(abs(x)))
    if -3 <= mag < 6:
        decimals = max(digits - 1 - mag, 0)
        return f"{x:{plus}.{decimals}f}"
    return f"{x:{plus}.{digits - 1}e}"


def duration(t_s: SupportsFloat) -> str:
    """A time span in the unit a person reads it in: ``45 s``, ``10 min``, ``1 h``, ``24 h``.

    Seconds below a minute, minutes below an hour, hours from there (up to 4 significant
    digits, no trailing zeros: ``1.5 h``, ``2.5 min``, ``0.5 s``).

    Parameters
    ----------
    t_s : float
        The span, s (finite, >= 0; anything else prints as seconds).
    """
    t = float(t_s)
    if not math.isfinite(t) or t < 60.0:
        return f"{t:.4g} s"
    if t < 3600.0:
        return f"{t / 60.0:.4g} min"
    return f"{t / 3600.0:.4g} h"


def plain(x: Any) -> str:
    """``repr(x)`` with numpy values as Python ones, for messages: ``np.float64(30.21)`` ->
    ``30.21``, ``np.int64(3)`` -> ``3``, an array -> its list; strings keep their quotes."""
    if isinstance(x, (np.generic, np.ndarray)):
        x = x.tolist()
    elif isinstance(x, (tuple, list)):
        x = type(x)(v.tolist() if isinstance(v, (np.generic, np.ndarray)) else v for v in x)
    return repr(x)
