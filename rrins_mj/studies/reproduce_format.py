"""Formatting shared by the reproduction's tables, claims and report.

The estimators' labels and colours (from their registration), significant-digit number
formatting (:func:`fmt_sig`), re-flowed text (:func:`wrap`, at most :data:`WIDTH` columns),
the lookups into the plain-number results dictionary (the content of ``results.json``) and
the text and Markdown table layouts.
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Sequence
from typing import Any

from rrins_mj.estimation import registry

__all__ = [
    "WIDTH", "MC_SHARE", "method_label", "short_label", "method_color", "AXES",
    "AXIS_TITLES", "ACCEL_UNIT", "GYRO_UNIT", "fmt_spec", "fmt_sig", "fmt_err", "wrap",
    "fmt_factor", "fmt_draws", "fmt_pct", "result_methods", "sensor_kinds", "sensor_name",
    "unit_label", "record_value", "crlb_value", "fmt_estimate", "fmt_tab3", "mc_record",
    "mc_records", "bound_ratios", "ratio_names", "sets_text", "text_table", "md_cell",
    "md_table",
]

#: Widest line of the default printed report, columns.
WIDTH = 100
#: Share of the Monte Carlo draws in which a claim must hold to count as reproduced.
MC_SHARE = 0.95

#: Colour and labels of the report's own rows (the estimators' come from their registration).
_OWN_COLORS = {"none": "0.35"}
_OWN_SHORT = {"tab3": "Tab. 3 values"}

#: A table: the header (a cell may have several lines, "a\nb") and the rows of cells.
TableRows = tuple[list[str], list[list[Any]]]


def method_label(m: str) -> str:
    """Legend label of an estimator (its registration), or the name itself."""
    return registry.get(m).label if m in registry.names() else m


def short_label(m: str) -> str:
    """Column label of an estimator (its registration; a dagger: beyond the paper)."""
    if m in registry.names():
        return registry.get(m).short
    return _OWN_SHORT.get(m, m)


def method_color(m: str) -> str | None:
    """Matplotlib colour of an estimator's curves (None: matplotlib's cycle)."""
    if m in registry.names():
        return registry.get(m).color
    return _OWN_COLORS.get(m)


#: The attitude-error axes, East, North, Up.
AXES = ("E", "N", "U")
#: The title of each axis in figures and tables.
AXIS_TITLES = ("East (tilt)", "North (tilt)", "Up (heading)")
#: The unit of accelerometer biases in reports.
ACCEL_UNIT = "µg"
#: The unit of gyro biases in reports.
GYRO_UNIT = "°/h"


# ---------------------------------------------------------------------------- helpers
def fmt_spec(v: Any, spec: str) -> str:
    """``format(v, spec)``, or "-" for None or a non-finite float."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def fmt_sig(v, sig: int = 3, sign: bool = False) -> str:
    """``v`` with at least ``sig`` significant digits, as text.

    Fixed point for ``1e-3 <= |v| < 1e5``, scientific otherwise: -0.44237 -> "-0.442",
    0.0000253 -> "2.53e-05", 195.24 -> "195", 0.00740 -> "0.00740". ``sign``: always a sign.
    None or a non-finite value gives "-".
    """
    if v is None:
        return "-"
    v = float(v)
    if not math.isfinite(v):
        return "-"
    sp = "+" if sign else ""
    if v == 0.0:
        return f"{v:{sp}.{sig - 1}f}"
    e = math.floor(math.log10(abs(v)))
    if -3 <= e < 5:
        return f"{v:{sp}.{max(sig - 1 - e, 0)}f}"
    return f"{v:{sp}.{sig - 1}e}"


def fmt_err(v: float | None) -> str:
    """An error (estimate - truth, or its percentage): signed, three significant digits."""
    return fmt_sig(v, 3, sign=True)


_GLUE = re.compile(r"(\d) (%|µg|°/h|s\b|Hz\b|arcsec\b)")


def wrap(text, indent: str = "", first: str = "", width: int = WIDTH) -> str:
    """``text`` re-flowed to ``width`` columns; words and numbers are never split or cut,
    and a number stays on the line of its unit ("1.23 %", "60 s").

    ``first`` starts the first line, ``indent`` the others.
    """
    text = _GLUE.sub("\\1\u00a0\\2", " ".join(str(text).split()))
    return textwrap.fill(text, width=width, initial_indent=first, subsequent_indent=indent,
                         break_long_words=False, break_on_hyphens=False).replace("\u00a0", " ")


def fmt_factor(v: float | None) -> str:
    """An improvement factor: 2-3 significant digits, "> 1e6" for an exact compensation."""
    if v is None or not math.isfinite(v):
        return "-"
    if v >= 1e6:
        return "> 1e6"     # exact compensation (noise off): the ratio is meaningless
    if v >= 1e4:
        return f"{v:.2e}"
    if v >= 100:
        return f"{v:.0f}"
    if v >= 10:
        return f"{v:.1f}"
    return f"{v:.2f}"


def fmt_draws(share: float, n: int) -> str:
    """A share of n Monte Carlo draws as "k/n" (exact, never rounded up to all)."""
    return f"{int(round(share * n))}/{n}"


def fmt_pct(share: float | None) -> str:
    """A share of draws in percent: 3 significant digits, "100" only when it is all of them."""
    if share is None:
        return "-"
    if share >= 1.0:
        return "100"
    v = 100.0 * share
    txt = f"{v:.1f}" if v >= 10 else fmt_sig(v, 3) if v > 0 else "0"
    return ">99.9" if txt == "100.0" else txt


def result_methods(results: dict) -> list[str]:
    """The estimators of a reproduction, in its order."""
    return [m for m in results["meta"]["methods"]]


def sensor_kinds(n: int) -> list[tuple[str, int]]:
    """The table rows of n sensors of each kind: ("accel", 0) ... ("gyro", n - 1)."""
    return [("accel", i) for i in range(n)] + [("gyro", i) for i in range(n)]


def sensor_name(kind: str, i: int) -> str:
    """Row label of sensor i (0-based) of a kind: "acc1", "gyro4"."""
    return f"{'acc' if kind == 'accel' else 'gyro'}{i + 1}"


def unit_label(kind: str) -> str:
    """The unit of a kind's biases in the tables (µg, °/h)."""
    return ACCEL_UNIT if kind == "accel" else GYRO_UNIT


def record_value(rec: dict | None, kind: str, key_a: str, key_g: str, i: int) -> Any:
    """Entry i of a method record's ``key_a`` (accel) or ``key_g`` (gyro) list; None when the
    method failed or the key is absent."""
    if rec is None or "error" in rec and isinstance(rec.get("error"), str):
        return None
    key = key_a if kind == "accel" else key_g
    v = rec.get(key)
    return None if v is None else v[i]


def crlb_value(gr: dict, kind: str, i: int, encoder: bool = False) -> float | None:
    """The 1-sigma CRLB of bias i of a kind in a group's record (µg, °/h); None without it."""
    c = gr.get("crlb_1sigma_encoder" if encoder else "crlb_1sigma")
    if not c:
        return None
    return c["accel_ug" if kind == "accel" else "gyro_dph"][i]


def fmt_estimate(v: float | None, kind: str) -> str:
    """An estimate or truth value: µg with 2 decimals, °/h with 6."""
    return fmt_spec(v, ".2f" if kind == "accel" else ".6f")


def fmt_tab3(v: float | None, kind: str) -> str:
    """A published Tab. 3 value at the paper's precision (1e-4 g with 4 decimals = µg with
    2; °/h with 4)."""
    return fmt_spec(v, ".2f" if kind == "accel" else ".4f")


def mc_record(results: dict, g: str, m: str) -> dict | None:
    """Method m's record of group g's stop-mean Monte Carlo (None: off or failed)."""
    mc = results["groups"][g].get("mc_stop_means")
    if not mc:
        return None
    rec = mc["methods"].get(m)
    return None if not rec or "error" in rec else rec


def mc_records(results: dict, m: str) -> dict | None:
    """{group: record} of method m's Monte Carlo, or None unless every group has one."""
    recs = {g: mc_record(results, g, m) for g in results["groups"]}
    return recs if recs and all(r is not None for r in recs.values()) else None


def bound_ratios(rec: dict) -> list[float]:
    """A Monte Carlo record's RMS error / CRLB ratios, accelerometers then gyros."""
    return list(rec.get("rms_over_crlb_accel", [])) + list(rec.get("rms_over_crlb_gyro", []))


def ratio_names(n: int) -> list[str]:
    """Labels of the ratios of :func:`bound_ratios`: "acc1" ... "gyro<n>"."""
    return [f"acc{i + 1}" for i in range(n)] + [f"gyro{i + 1}" for i in range(n)]


def sets_text(sets: dict) -> str:
    """{group: sensor indices (1-based)} as "G1 acc1+acc2, G2 none"."""
    return ", ".join(f"G{g} " + ("none" if not s else "+".join(f"acc{i}" for i in s))
                     for g, s in sets.items())


def text_table(head: Sequence[str], rows: Sequence[Sequence[Any]],
               title: str | None = None) -> str:
    """A right-aligned text table; a header may have several lines ("a\\nb"), bottom-aligned;
    the title is wrapped to :data:`WIDTH`."""
    hl = [str(h).split("\n") for h in head]
    nh = max(len(x) for x in hl)
    hl = [[""] * (nh - len(x)) + x for x in hl]
    w = [max([len(t) for t in hl[j]] + [len(str(r[j])) for r in rows if j < len(r)])
         for j in range(len(head))]
    lines = [] if title is None else [wrap(title)]
    for k in range(nh):
        lines.append("  ".join(hl[j][k].rjust(w[j]) for j in range(len(head))).rstrip())
    lines.append("  ".join("-" * w[j] for j in range(len(head))))
    for r in rows:
        lines.append("  ".join(str(x).rjust(w[j]) for j, x in enumerate(r)).rstrip())
    return "\n".join(lines)


def md_cell(x: Any) -> str:
    """A Markdown table cell: one line, "|" escaped."""
    return " ".join(str(x).split("\n")).strip().replace("|", "\\|")


def md_table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table (multi-line header cells joined into one line)."""
    lines = ["| " + " | ".join(md_cell(h) for h in head) + " |",
             "|" + "|".join(["---"] * len(head)) + "|"]
    lines += ["| " + " | ".join(md_cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)
