"""The one progress bar of the package: a tqdm bar on stderr, drawn only on a terminal.

A bar redraws itself with carriage returns; written to a file or a pipe (a log, CI, ``2>&1 |
tee``) those are noise, so :func:`progress_bar` turns the bar off whenever ``sys.stderr`` is
not a terminal, as well as when the caller asks for none (``--quiet``). Everything that shows
progress goes through it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any

from tqdm.auto import tqdm

__all__ = [
    "stderr_is_terminal", "progress_bar",
]


def stderr_is_terminal() -> bool:
    """True when ``sys.stderr`` is an interactive terminal (a bar is worth drawing)."""
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):      # replaced or closed stream
        return False


def progress_bar(iterable: Iterable[Any] | None = None, *, desc: str, unit: str,
                 total: int | None = None, enabled: bool = True, **kwargs: Any) -> Any:
    """A tqdm progress bar on stderr, disabled unless ``enabled`` and stderr is a terminal.

    Parameters
    ----------
    iterable : iterable or None
        What to iterate over (None: a manual bar, ``update()`` it).
    desc, unit : str
        The bar's label and the unit of its count.
    total : int or None
        The count at the end (default: ``len(iterable)`` where it has one).
    enabled : bool
        False: no bar (the caller's ``--quiet``).
    **kwargs
        Further tqdm options (``initial``, ``delay``, ``dynamic_ncols``).

    Returns
    -------
    tqdm
        Iterates like ``iterable``; ``update``, ``close`` and ``set_postfix_str`` work (and
        do nothing) when disabled.
    """
    return tqdm(iterable, desc=desc, unit=unit, total=total, file=sys.stderr,
                disable=not (enabled and stderr_is_terminal()), **kwargs)
