"""Tables of results: pandas DataFrames (the optional ``pandas`` extra) and plain HTML.

The results' ``to_dataframe()`` methods import pandas through :func:`require_pandas`, so the
package works without it; their ``_repr_html_`` (a notebook's display) builds its table with
:func:`html_table`, which needs nothing beyond the standard library.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from types import ModuleType

from rrins_mj.core.exceptions import ConfigurationError

__all__ = ["html_table", "require_pandas"]


def require_pandas() -> ModuleType:
    """The ``pandas`` module, or a one-line ConfigurationError saying how to install it."""
    try:
        import pandas
    except ImportError:
        raise ConfigurationError("to_dataframe() needs pandas: pip install 'rrins-mj[pandas]'"
                                 ) from None
    return pandas


def html_table(columns: Sequence[str], rows: Sequence[Sequence[object]], *,
               caption: str = "") -> str:
    """A plain HTML table: a header row of ``columns``, then one row per entry of ``rows``.

    Parameters
    ----------
    columns : sequence of str
        The header cells.
    rows : sequence of sequences
        The cells, already formatted (``str()`` of each is written, HTML-escaped).
    caption : str
        Text above the table (escaped); empty: none.

    Returns
    -------
    str
    """
    out = ["<table>"]
    if caption:
        out.append(f"<caption>{html.escape(caption)}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
               + "</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)
