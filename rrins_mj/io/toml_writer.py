"""Write TOML that reads like a hand-written file (Python's ``tomllib`` only reads TOML).

Scalars and short arrays stay on one line, a long array of rows gets one row per line,
tables and arrays of tables follow their parent's scalars, floats are written in their
shortest round-trip form. Enough for the package's scenario files; not a general TOML writer
(no dates, no inline tables, keys must be bare).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

__all__ = [
    "MAX_INLINE", "edge_float", "dumps",
]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
#: Arrays whose one-line form is longer than this are written one element per line.
MAX_INLINE = 88


def edge_float(x: float, digits: int = 15) -> float:
    """``x`` rounded to ``digits`` significant digits, so unit conversions print cleanly.

    ``1e-4 * g / (1e-6 * g)`` with the paper's ``g`` is ``100.00000000000001``; this returns
    ``100.0``. Fifteen digits is below double precision's resolution of a converted value yet
    far above any physical meaning in a scenario file.
    """
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return x + 0.0  # -0.0 -> 0.0
    return float(f"{x:.{digits}g}")


def _scalar(v: object) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            return "nan" if math.isnan(f) else ("inf" if f > 0 else "-inf")
        text = repr(f)
        return text
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as a TOML value")


def _value(v: object, indent: str = "") -> str:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        items = [_value(x, indent + "  ") for x in v]
        one_line = "[" + ", ".join(items) + "]"
        if len(one_line) <= MAX_INLINE or not v:
            return one_line
        inner = indent + "  "
        return "[\n" + "".join(f"{inner}{x},\n" for x in items) + indent + "]"
    return _scalar(v)


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _is_table_array(v: object) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _emit(d: dict, path: tuple[str, ...], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in d.items()
               if not isinstance(v, dict) and not _is_table_array(v)]
    for k, v in scalars:
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            sub = path + (k,)
            lines.append("")
            lines.append("[" + ".".join(_key(p) for p in sub) + "]")
            _emit(v, sub, lines)
        elif _is_table_array(v):
            sub = path + (k,)
            for item in v:
                lines.append("")
                lines.append("[[" + ".".join(_key(p) for p in sub) + "]]")
                _emit(item, sub, lines)


def dumps(data: dict, *, header: str | None = None) -> str:
    """TOML text of a nested dictionary.

    Parameters
    ----------
    data : dict
        str keys; values: bool, int, float, str, lists of these (nested lists allowed),
        dicts (tables) and lists of dicts (arrays of tables).
    header : str, optional
        Comment lines put at the top (each prefixed with ``#`` and a space).

    Returns
    -------
    str
    """
    lines: list[str] = []
    if header:
        lines.extend(f"# {line}".rstrip() for line in header.splitlines())
        lines.append("")
    _emit(data, (), lines)
    text = "\n".join(lines).strip("\n") + "\n"
    return re.sub(r"\n{3,}", "\n\n", text)
