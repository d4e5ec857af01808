"""The reproduction's reports: the printed text (:func:`text_report`) and ``report.md``.

Everything here reads the plain-number results dictionary (the content of ``results.json``):
units are in the keys (``accel_ug`` µg with 1 g = the scenario's gravity, ``gyro_dph`` °/h,
``phi_arcsec`` arcsec). The printed report fits
:data:`~rrins_mj.studies.reproduce_format.WIDTH` columns: text is re-flowed (``wrap``), never
cut, and tables that would be wider are split; ``text_report(results, wide=True)`` adds the
full-width tables. Errors carry at least three significant digits (``fmt_sig``). The tables
are in :mod:`rrins_mj.studies.reproduce_tables`, the claims in
:mod:`rrins_mj.studies.reproduce_claims` and the figures in
:mod:`rrins_mj.studies.reproduce_figures`.
"""

from __future__ import annotations

import math
from pathlib import Path

from rrins_mj.studies.reproduce_format import fmt_sig, md_cell, md_table, text_table, wrap
from rrins_mj.studies.reproduce_tables import (
    ERROR_LEGEND,
    TAB3_LEGEND,
    align_comp_rows,
    align_rows,
    align_summary_rows,
    error_rows,
    mc_align_pos_rows,
    mc_align_pos_runs_rows,
    mc_align_rows,
    mc_align_runs_rows,
    mc_bound_rows,
    mc_error_rows,
    mc_failures,
    mc_runs_rows,
    position_rows,
    sensors_rows,
    tab3_compare_rows,
    tab3_rows,
)

__all__ = [
    "text_report", "markdown_report", "printed_report",
]


def _group_title(results, g):
    gr = results["groups"][g]
    pos = " -> ".join("[" + ", ".join(f"{x:g}" for x in p) + "]" for p in gr["positions_deg"])
    d = gr.get("pair_observability_D_over_cos3L")
    dtxt = "" if d is None else f"; pair observability D/cos³L = {d:+.3f}"
    return f"Group {g}: positions {pos} deg (roll, pitch, heading){dtxt}"


def _merged_notes(warnings_by_method):
    """[(methods, text)]: a warning that differs between methods only by the method's name
    is given once for all of them."""
    merged = {}
    for m, notes in warnings_by_method.items():
        for note in notes:
            merged.setdefault(note.replace(f"method '{m}'", "method {method}"), []).append(m)
    out = []
    for key, ms in merged.items():
        names = [f"'{m}'" for m in ms]
        who = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        out.append((ms, key.replace("method {method}",
                                    ("method " if len(ms) == 1 else "methods ") + who)))
    return out


def _verdict(v):
    return {True: "yes", False: "NO", "partly": "partly"}.get(v, str(v))


def _mc_intro(results):
    meta = results["meta"]
    N = meta.get("mc_draws") or 0
    if not N:
        return None
    return (f"Monte Carlo of the stop means: {N} draws per group of the per-stop means at the "
            f"simulated stop attitudes, from their exact distribution for constant biases and "
            f"white noise (mean = ideal stationary reading + bias, std = per-sample sigma / "
            f"sqrt(samples)); every method estimates from the same draws. r = RMS error / 1σ "
            f"CRLB (encoder-aided: against the encoder bound, which assumes 1 arcsec encoder "
            f"errors while the simulated encoders are error-free, so r < 1 is expected); its "
            f"relative "
            f"uncertainty is 1/sqrt(2N) = {1 / math.sqrt(2 * N):.3f}. Rule: {meta['mc_rule']}; "
            f"here 1 ± {meta['mc_tolerance']:.4f}.")


def text_report(results: dict, wide: bool = False) -> str:
    """The report printed by ``rrins-mj reproduce``.

    Every line is at most :data:`WIDTH` (100) columns; nothing is cut (long text is wrapped).
    ``wide`` adds the full-width tables (all columns side by side, wider lines).
    """
    meta = results["meta"]
    N = meta.get("mc_draws") or 0
    out = [wrap("rrins-mj reproduce: the paper's simulation (docs/method.md §4: `rrins-mj docs "
                "method 4`) through the MuJoCo gimbal"),
           wrap(f"g = {meta['g_unit_mps2']:g} m/s², L = 40°, ω_ie = 15.041 °/h; "
                f"{meta['dwell_s']:g} s per position; {meta['rate_assumption']}; seed "
                f"{meta['seed']}, runs {meta['runs']}, Monte Carlo "
                + (f"{N} draws per group" if N else "off"), first="  ", indent="    "),
           wrap("noise: " + meta["noise_interpretation"], first="  ", indent="    "),
           wrap(f"units: accelerometer biases in µg of the paper's g (1 g = "
                f"{meta['g_unit_mps2']:g} m/s², so the tables compare with the paper's; the other "
                "commands print µg of standard gravity, 9.80665 m/s²), gyro biases in °/h, "
                "angles in arcsec; err % = (estimate − truth) / truth; † = beyond the paper "
                "(encoder-aided)", first="  ", indent="    "), ""]
    out += [wrap("Tab. 3 columns: " + TAB3_LEGEND), wrap(ERROR_LEGEND), ""]
    for g in results["groups"]:
        out.append(wrap("Tab. 3 — " + _group_title(results, g)))
        out.append(text_table(*tab3_compare_rows(results, g)))
        out.append("")
        out.append(text_table(*error_rows(results, g),
                              f"Group {g}: estimate − truth on the tabulated noise draw"))
        if wide:
            out.append("")
            out.append(text_table(*tab3_rows(results, g), f"Group {g}, full width"))
        for ms_, note in _merged_notes(results["groups"][g].get("warnings", {})):
            out.append(wrap(f"note ({', '.join(ms_)}): {note}", first="  ", indent="    "))
        mc = mc_runs_rows(results, g, wide=False)
        if mc:
            out.append("")
            out.append(text_table(*mc, f"Group {g} over {meta['runs']} runs of the whole "
                                        "pipeline: RMS error and RMS / CRLB"))
            full = mc_runs_rows(results, g) if wide else None
            if full:
                out.append(text_table(*full, f"Group {g} over {meta['runs']} runs, full width"))
        out.append("")
    bound = mc_bound_rows(results)
    if bound:
        out.append(wrap(_mc_intro(results)))
        out.append(text_table(*bound, f"RMS error / CRLB over {N} Monte Carlo draws"))
        for note in mc_failures(results):
            out.append(wrap("note: " + note, first="  ", indent="    "))
        out.append("")
        if wide:
            for g in results["groups"]:
                t = mc_error_rows(results, g)
                if t:
                    out.append(text_table(*t, f"Group {g}: Monte Carlo mean and RMS error "
                                             f"({N} draws), full width"))
                    out.append("")
    if "alignment" in results:
        al = results["alignment"]
        out.append(text_table(*position_rows(results),
                              "Tab. 4 positions (deg) and the uncompensated alignment error φ "
                              "(arcsec); * = level position"))
        out.append("")
        ms = [m for m in ("paper", "joint") if m in meta["methods"]]
        for g in al["compensated"]:
            out.append(text_table(
                *align_comp_rows(results, g, ms), f"Tab. 4 alignment error φ (arcsec) with "
                f"compensation from Group {g}'s estimates; × = improvement factor"))
            out.append("")
            if wide:
                out.append(text_table(*align_rows(results, g),
                                      f"Group {g}'s compensation, full width"))
                out.append("")
        out.append(text_table(*align_summary_rows(results), "Improvement factors, all methods "
                              "(all 4 sensors, H⁺), one noise draw"))
        out.append("")
        out.append(text_table(*sensors_rows(results), "Minimum improvement factor over the 8 "
                              "positions by sensors used in the alignment ('Tab. 3 values' = "
                              "compensation with the paper's published estimates)"))
        out.append("")
        for t, title in ((mc_align_rows(results),
                          f"Alignment over {N} Monte Carlo draws (all 4 sensors): median "
                          f"factors and the share of draws (%) above the paper's figures"),
                         (mc_align_pos_rows(results),
                          f"Share of the {N} Monte Carlo draws (%) with the factor |φ_unc| / "
                          f"|φ_comp| above 10× at each Tab. 4 position (* = level)"),
                         (mc_align_runs_rows(results), f"Alignment over {meta['runs']} runs of the "
                                                       "whole pipeline (all 4 sensors)"),
                         (mc_align_pos_runs_rows(results), f"Median factor per position over "
                                                           f"{meta['runs']} runs")):
            if t:
                out.append(text_table(*t, title))
                out.append("")
    out.append("Claims")
    for c in results.get("claims", []):
        out.append(wrap(c["claim"], first=f"  [{_verdict(c['reproduced']):>8}] ",
                        indent=" " * 13))
        out.append(wrap(c["paper"], first=" " * 13 + "paper: ", indent=" " * 20))
        out.append(wrap(c["ours"], first=" " * 13 + "ours:  ", indent=" " * 20))
    out.append("")
    t = meta.get("timing_s", {})
    parts = [f"{label} {t[k]:.1f} s" for k, label in (
        ("physics", "MuJoCo"), ("estimation_alignment", "estimation and alignment"),
        ("monte_carlo_and_bounds", "Monte Carlo and bounds"), ("figures", "figures"))
        if k in t]
    out.append(wrap(f"wall time {meta.get('wall_time_s', float('nan')):.1f} s"
                    + (" (" + ", ".join(parts) + ")" if parts else "")))
    return "\n".join(out)


#: Where a reader of a report finds the docs/method.md it cites (a wheel has no docs/ folder).
_DOCS_POINTER = ("`rrins-mj docs` prints where it is installed, `rrins-mj docs method 6.4` "
                 "prints its §6.4.")


def markdown_report(results: dict) -> str:
    """``report.md``: the tables, the paper's numbers beside ours, the claims."""
    meta = results["meta"]
    N = meta.get("mc_draws") or 0
    L = ["# Reproduction of the paper's simulation (Zou et al. 2023, Tab. 2-4)", "",
         f"Generated by `{meta['command']}` (rrins-mj {meta['version']}) at "
         f"{meta['created_utc']}; wall time {meta.get('wall_time_s', float('nan')):.1f} s.", "",
         "Sections cited as docs/method.md §N are those of the method document that ships "
         f"with rrins-mj: {_DOCS_POINTER}", "",
         "## Set-up", "",
         "| quantity | value |", "|---|---|",
         f"| Earth | g = {meta['g_unit_mps2']:g} m/s², ω_ie = 15.041 °/h, L = 40° (paper) |",
         "| accelerometer biases | [100, 200, 300, 400] µg (paper: [1, 2, 3, 4] × 1e-4 g) |",
         "| gyro biases | [0.01, 0.02, 0.03, 0.04] °/h (paper) |",
         "| white noise | σ_a = 5 µg (paper: 5e-6 g), σ_g = 5e-3 °/h (paper), per-sample std "
         "(our reading) |",
         f"| IMU rate | {meta['imu_rate_hz']:g} Hz (**our assumption**: the paper states none) |",
         f"| data per position | {meta['dwell_s']:g} s (paper: 1 min) |",
         "| gimbal | MuJoCo 3-axis gimbal, physics slews with settling detection; stationary "
         "dwells in closed form (exact on a quiet base) |",
         f"| noise draws | {meta['runs']} (seed {meta['seed']}; {meta['seeding']}) |",
         "| Monte Carlo of the stop means | "
         + (f"{N} draws per group |" if N else "off |"), "",
         "**Units.** Accelerometer biases in µg of the paper's g (1 g = "
         f"{meta['g_unit_mps2']:g} m/s², so the tables compare with the paper's digit for digit; "
         "the other commands print µg of standard gravity, 9.80665 m/s²), gyro biases in °/h, "
         "angles in arcsec.", "",
         "**Noise interpretation.** " + meta["noise_interpretation"], "",
         "**Methods.** `paper`: the paper's linearised per-combination solve, averaged over "
         "the 3 combinations that contain each device (docs/method.md §2). `exact`: the same "
         "invariant equations solved without dropping the quadratic terms. `joint`: all 8 "
         "biases from the least-squares body vectors plus parity, noise-weighted Gauss-Newton "
         "(docs/method.md §6.3). `encoder`†: also uses the gimbal encoders' relative rotations "
         "(beyond the paper). 1σ CRLB: docs/method.md §6.4 with the attitude of every stop "
         "unknown; 'CRLB enc.' with the encoder-known rotations.", ""]
    L += ["## Claims", "", "| claim | paper | ours | reproduced |", "|---|---|---|---|"]
    for c in results.get("claims", []):
        L.append(f"| {md_cell(c['claim'])} | {md_cell(c['paper'])} | {md_cell(c['ours'])} | "
                 f"**{_verdict(c['reproduced'])}** |")
    L += [""]
    L += ["How each claim is judged:", ""]
    L += [f"- *{md_cell(c['claim'])}*: {c['evidence']}" for c in results.get("claims", [])]
    L += [""]
    L += ["## Tab. 3: zero-bias estimates", "",
          "Accelerometers in µg, gyros in °/h; err % = (estimate − truth)/truth. "
          + TAB3_LEGEND + " Then the estimate and its error % of every method on the noisy "
          "run. † beyond the paper.", ""]
    for g in results["groups"]:
        L += [f"### {_group_title(results, g)}", ""]
        L += [md_table(*tab3_rows(results, g)), ""]
        for m, notes in results["groups"][g].get("warnings", {}).items():
            for note in notes:
                L.append(f"*Note ({m}): {note}*")
                L.append("")
        gr = results["groups"][g]
        L.append(f"Slew time {', '.join(f'{t:.2f}' for t in gr['slew_time_s'])} s, "
                 f"settle time {', '.join(f'{t:.2f}' for t in gr['settle_time_s'])} s, "
                 f"{gr['samples_per_stop'][0]} samples per stop; std of one stop's mean "
                 f"{fmt_sig(gr['mean_noise']['accel_ug'][0])} µg and "
                 f"{fmt_sig(gr['mean_noise']['gyro_dph'][0])} °/h.")
        L.append("")
        mc = mc_runs_rows(results, g)
        if mc:
            L += [f"Over {meta['runs']} runs of the whole pipeline:", "", md_table(*mc), ""]
        t = mc_error_rows(results, g)
        if t:
            L += [f"Monte Carlo of the stop means ({N} draws): mean and RMS error, RMS / CRLB:",
                  "", md_table(*t), ""]
        for m, rec in gr["methods"].items():
            if "error" in rec:
                L.append(f"*{m}: {rec['error']}*")
        if gr.get("crlb_error"):
            L.append(f"*CRLB: {gr['crlb_error']}*")
        L.append("")
    bound = mc_bound_rows(results)
    if bound:
        L += ["## Monte Carlo: which methods sit at the bound", "", _mc_intro(results), "",
              md_table(*bound), ""]
        L += [f"*{note}*" for note in mc_failures(results)]
    if "alignment" in results:
        al = results["alignment"]
        L += ["## Tab. 4: alignment without and with compensation", "",
              "Analytic coarse alignment (docs/method.md §3, all 4 sensors by least squares) "
              "at the eight Tab. 4 positions, slewed on the MuJoCo gimbal in one schedule with "
              "the same sensor errors and its own noise draw. φ = (φ_E, φ_N, φ_U) in arcsec "
              "with C_est = (I − [φ×]) C_true; × = uncompensated / compensated (|φ| and φ_U); "
              f"* = level position ({al['level_definition']}).", ""]
        L += [md_table(*align_summary_rows(results)), ""]
        L += ["Minimum improvement factor over the 8 positions, by the sensors used in the "
              "alignment (all 4 by least squares, or one 3-sensor combination), including "
              "compensation with the paper's own published Tab. 3 estimates:", "",
              md_table(*sensors_rows(results)), "",
              "The same with the noise switched off (bias estimates and alignment stops):", "",
              md_table(*sensors_rows(results, noise_free=True)), ""]
        t, tp = mc_align_rows(results), mc_align_pos_rows(results)
        if t and tp:
            L += [f"Monte Carlo ({N} draws; draw i of the Tab. 4 stop means compensated with "
                  f"draw i of every group's bias estimates; all 4 sensors):", "",
                  md_table(*t), "", "Share of the draws (%) above 10× at each position:", "",
                  md_table(*tp), ""]
        mca, mcp = mc_align_runs_rows(results), mc_align_pos_runs_rows(results)
        if mca and mcp:
            L += [f"Over {meta['runs']} runs of the whole pipeline (all 4 sensors):", "",
                  md_table(*mca), "", md_table(*mcp), ""]
        for g in al["compensated"]:
            L += [f"### Compensation from Group {g}'s estimates", "",
                  md_table(*align_rows(results, g)), ""]
    if results.get("figures"):
        L += ["## Figures", ""]
        for p in results["figures"]:
            name = Path(p).name
            L += [f"![{name}]({name})", ""]
    L += ["---", "† beyond the paper.", "",
          f"docs/method.md §N: the method document shipped with rrins-mj; {_DOCS_POINTER}", ""]
    return "\n".join(L)


def printed_report(results: dict, *, wide: bool = False, written: bool = True) -> str:
    """What ``rrins-mj reproduce`` prints: :func:`text_report` and the files it wrote.

    Parameters
    ----------
    results : dict
        As returned by :func:`rrins_mj.studies.reproduce.reproduce`; with an ``"out"`` entry
        (the output directory) the last line names the files written there.
    wide : bool
        Also the full-width tables (lines wider than 100 columns).
    written : bool
        Whether ``results.json`` and ``report.md`` were written (``reproduce(write=True)``).
    """
    text = text_report(results, wide=wide)
    if results.get("out") is None:
        return text
    names = (["results.json", "report.md"] if written else []) + \
        [Path(p).name for p in results.get("figures", [])]
    return text + "\n\n" + wrap(f"wrote to {results['out']}: " + ", ".join(names), indent="  ")

