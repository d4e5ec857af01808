"""The reproduction's tables: header and rows (strings) from the results dictionary.

Units are in the keys of the results (``accel_ug`` µg, ``gyro_dph`` °/h, ``phi_arcsec``
arcsec); the rows are laid out by :func:`rrins_mj.studies.reproduce_format._text_table` and
``md_table``.
"""

from __future__ import annotations

import numpy as np

from rrins_mj.studies.reproduce_format import (
    TableRows,
    bound_ratios,
    crlb_value,
    fmt_err,
    fmt_estimate,
    fmt_factor,
    fmt_pct,
    fmt_sig,
    fmt_spec,
    fmt_tab3,
    method_label,
    ratio_names,
    record_value,
    result_methods,
    sensor_kinds,
    sensor_name,
    short_label,
    unit_label,
)

__all__ = [
    "tab3_rows", "tab3_compare_rows", "error_rows", "TAB3_LEGEND", "ERROR_LEGEND",
    "mc_bound_rows", "mc_failures", "mc_error_rows", "sensors_rows", "position_rows",
    "align_comp_rows", "align_rows", "mc_align_rows", "mc_align_pos_rows",
    "mc_align_runs_rows", "mc_align_pos_runs_rows", "mc_runs_rows", "align_summary_rows",
]


def tab3_rows(results: dict, group: str) -> TableRows:
    """Header and rows of the full Tab. 3-like table for one group (strings, µg and °/h)."""
    gr = results["groups"][group]
    tab3 = results["paper"]["tab3"].get(group)
    ms = result_methods(results)
    n = len(gr["truth"]["accel_ug"])
    head = ["sensor", "unit", "truth", "Tab. 3", "paper σ=0", "σ paper", "z Tab.3"]
    for m in ms:
        head += [short_label(m), "err %"]
    head += ["CRLB 1σ", "CRLB enc. 1σ"]
    rows = []
    for kind, i in sensor_kinds(n):
        ka = "accel_ug" if kind == "accel" else "gyro_dph"
        v_nf, sig, z = _paper_nf(gr, tab3, kind, i)
        r = [sensor_name(kind, i), unit_label(kind), fmt_estimate(gr["truth"][ka][i], kind),
             fmt_tab3(tab3[ka][i], kind) if tab3 else "-", fmt_estimate(v_nf, kind), fmt_sig(sig),
             fmt_spec(z, "+.2f")]
        for m in ms:
            rec = gr["methods"].get(m)
            r.append(fmt_estimate(record_value(rec, kind, "accel_ug", "gyro_dph", i), kind))
            r.append(fmt_err(record_value(rec, kind, "accel_error_pct", "gyro_error_pct", i)))
        r.append(fmt_sig(crlb_value(gr, kind, i)))
        r.append(fmt_sig(crlb_value(gr, kind, i, encoder=True)))
        rows.append(r)
    return head, rows


def _paper_nf(gr, tab3, kind, i):
    """The noise-free paper estimate, its propagated std and z of the published value."""
    ka = "accel_ug" if kind == "accel" else "gyro_dph"
    ks = "accel_sigma_reported_ug" if kind == "accel" else "gyro_sigma_reported_dph"
    nf = gr["noise_free"].get("paper") or {}
    v_nf = record_value(nf, kind, "accel_ug", "gyro_dph", i)
    sig = nf[ks][i] if ks in nf else None
    z = (tab3[ka][i] - v_nf) / sig if (tab3 and v_nf is not None and sig) else None
    return v_nf, sig, z


def tab3_compare_rows(results: dict, group: str) -> TableRows:
    """The paper's Tab. 3 beside the paper method with the noise off and the bounds."""
    gr = results["groups"][group]
    tab3 = results["paper"]["tab3"].get(group)
    n = len(gr["truth"]["accel_ug"])
    head = ["sensor", "unit", "truth", "Tab. 3", "paper\nσ=0", "σ paper", "z Tab.3",
            "CRLB 1σ", "CRLB enc.\n1σ"]
    rows = []
    for kind, i in sensor_kinds(n):
        ka = "accel_ug" if kind == "accel" else "gyro_dph"
        v_nf, sig, z = _paper_nf(gr, tab3, kind, i)
        rows.append([sensor_name(kind, i), unit_label(kind), fmt_estimate(gr["truth"][ka][i], kind),
                     fmt_tab3(tab3[ka][i], kind) if tab3 else "-", fmt_estimate(v_nf, kind),
                     fmt_sig(sig), fmt_spec(z, "+.2f"), fmt_sig(crlb_value(gr, kind, i)),
                     fmt_sig(crlb_value(gr, kind, i, encoder=True))])
    return head, rows


def error_rows(results: dict, group: str) -> TableRows:
    """Estimate − truth and its percentage per method on the tabulated noise draw."""
    gr = results["groups"][group]
    ms = result_methods(results)
    n = len(gr["truth"]["accel_ug"])
    head = ["sensor", "unit"]
    for m in ms:
        head += [f"{short_label(m)}\nerror", "\nerr %"]
    rows = []
    for kind, i in sensor_kinds(n):
        r = [sensor_name(kind, i), unit_label(kind)]
        for m in ms:
            rec = gr["methods"].get(m)
            r.append(fmt_err(record_value(rec, kind, "accel_error_ug", "gyro_error_dph", i)))
            r.append(fmt_err(record_value(rec, kind, "accel_error_pct", "gyro_error_pct", i)))
        rows.append(r)
    return head, rows


#: The legend under the Tab. 3 comparison.
TAB3_LEGEND = (
    "truth = simulated bias; Tab. 3 = the paper's published estimate; paper σ=0 = the paper's "
    "method on the same run with the noise switched off (its deterministic linearisation "
    "error); σ paper = that method's own noise std (first-order propagation); z Tab.3 = "
    "(Tab. 3 − paper σ=0) / σ paper; CRLB 1σ = Cramér-Rao bound with every stop's attitude "
    "unknown; CRLB enc. = with encoder-known rotations (1 arcsec encoder error).")
#: The legend under the table of errors.
ERROR_LEGEND = (
    "error = estimate − truth of every method on the tabulated noise draw, err % = error / "
    "truth; † = beyond the paper.")


def mc_bound_rows(results: dict) -> TableRows | None:
    """The Monte Carlo verdict: RMS error / CRLB per group, method and bias."""
    n = len(next(iter(results["groups"].values()))["truth"]["accel_ug"])
    head = ["group", "method"] + ratio_names(n) + ["max\n|r − 1|", "at the\nbound"]
    rows = []
    for g in results["groups"]:
        mc = results["groups"][g].get("mc_stop_means")
        if not mc:
            continue
        for m, rec in mc["methods"].items():
            if "rms_over_crlb_accel" not in rec:      # failed or no bound: see mc_failures
                rows.append([f"G{g}", short_label(m)] + ["-"] * (2 * n + 1)
                            + ["failed"])
                continue
            rel = rec["relative_to_bound"]
            rows.append([f"G{g}", short_label(m)]
                        + [f"{v:.3f}" for v in bound_ratios(rec)]
                        + [f"{rec['max_abs_deviation']:.4f}",
                           "yes" if rel == "at" else f"no, {rel}"])
    return (head, rows) if rows else None


def mc_failures(results: dict) -> list[str]:
    """Why a method has no Monte Carlo ratios in a group ("G2 encoder: ...")."""
    out = []
    for g, gr in results["groups"].items():
        for m, rec in (gr.get("mc_stop_means") or {}).get("methods", {}).items():
            if "rms_over_crlb_accel" not in rec:
                out.append(f"G{g} {m}: {rec.get('error', 'no CRLB to compare with')}")
    return out


def mc_error_rows(results: dict, group: str) -> TableRows | None:
    """Monte Carlo mean and RMS error per method and bias (µg, °/h) beside the CRLB."""
    gr = results["groups"][group]
    mc = gr.get("mc_stop_means")
    if not mc:
        return None
    ms = [m for m, rec in mc["methods"].items() if "error" not in rec]
    n = len(gr["truth"]["accel_ug"])
    head = ["sensor", "unit", "CRLB 1σ", "CRLB enc. 1σ"]
    for m in ms:
        head += [f"{short_label(m)} mean err", "RMS err", "RMS/CRLB"]
    rows = []
    for kind, i in sensor_kinds(n):
        k = "accel_ug" if kind == "accel" else "gyro_dph"
        r = [sensor_name(kind, i), unit_label(kind), fmt_sig(crlb_value(gr, kind, i)),
             fmt_sig(crlb_value(gr, kind, i, encoder=True))]
        for m in ms:
            rec = mc["methods"][m]
            r.append(fmt_err(rec[f"mean_error_{k}"][i]))
            r.append(fmt_sig(rec[f"rms_error_{k}"][i]))
            rk = "rms_over_crlb_accel" if kind == "accel" else "rms_over_crlb_gyro"
            r.append(f"{rec[rk][i]:.3f}" if rk in rec else "-")
        rows.append(r)
    return head, rows


def sensors_rows(results: dict, noise_free: bool = False) -> TableRows:
    """Min improvement factor over the positions per (group, source) and sensor set."""
    al = results["alignment"]
    by = al["by_sensors_noise_free" if noise_free else "by_sensors"]
    skeys = list(by)
    head = ["comp.\nfrom", "source"] + [("all 4\n(H⁺) min ×" if k == "all" else
                                         "sensors\n" + ",".join(k) + " min ×") for k in skeys]
    rows = []
    for g in by[skeys[0]]:
        for m in by[skeys[0]][g]:
            r = [f"Group {g}", short_label(m)]
            for k in skeys:
                sm = by[k].get(g, {}).get(m)
                r.append(fmt_factor(sm["factor_total_min"]) if sm else "-")
            rows.append(r)
    return head, rows


def position_rows(results: dict) -> TableRows:
    """The Tab. 4 positions and the uncompensated alignment error there (arcsec)."""
    al = results["alignment"]
    head = ["pos", "roll°", "pitch°", "head°", "none\nφE", "\nφN", "\nφU", "\n|φ|"]
    rows = []
    unc = al["uncompensated"]
    for k, pos in enumerate(al["positions_deg"]):
        lev = "*" if (k + 1) in al["level_positions"] else ""
        rows.append([f"{k + 1}{lev}"] + [f"{x:g}" for x in pos]
                    + [fmt_sig(v) for v in unc["phi_arcsec"][k]] + [fmt_sig(unc["norm_arcsec"][k])])
    return head, rows


def align_comp_rows(results: dict, group: str, methods=("paper", "joint")) -> TableRows:
    """Compensated alignment error (arcsec) and improvement factors for one group."""
    al = results["alignment"]
    comp = al["compensated"].get(group, {})
    ms = [m for m in methods if m in comp]
    head = ["pos"]
    for m in ms:
        head += [f"{short_label(m)}\nφE", "\nφN", "\nφU"]
    for m in ms:
        head += [f"{short_label(m)}\n×|φ|", "\n×φU"]
    rows = []
    for k in range(len(al["positions_deg"])):
        lev = "*" if (k + 1) in al["level_positions"] else ""
        r = [f"{k + 1}{lev}"]
        for m in ms:
            r += [fmt_sig(v) for v in comp[m]["phi_arcsec"][k]]
        for m in ms:
            r += [fmt_factor(comp[m]["factor_total"][k]), fmt_factor(comp[m]["factor_U"][k])]
        rows.append(r)
    return head, rows


def align_rows(results: dict, group: str, methods=None) -> TableRows:
    """Header and rows of the full alignment table (phi in arcsec, factors) for one group."""
    al = results["alignment"]
    ms = methods or list(al["compensated"].get(group, {}))
    head = ["pos", "roll°", "pitch°", "head°", "none φE", "φN", "φU"]
    for m in ms:
        head += [f"{m} φE", "φN", "φU"]
    for m in ms:
        head += [f"{m} ×|φ|", "×φU"]
    rows = []
    for k, pos in enumerate(al["positions_deg"]):
        lev = "*" if (k + 1) in al["level_positions"] else ""
        r = [f"{k + 1}{lev}"] + [f"{x:g}" for x in pos]
        r += [fmt_sig(v) for v in al["uncompensated"]["phi_arcsec"][k]]
        for m in ms:
            c = al["compensated"][group][m]
            r += [fmt_sig(v) for v in c["phi_arcsec"][k]]
        for m in ms:
            c = al["compensated"][group][m]
            r += [fmt_factor(c["factor_total"][k]), fmt_factor(c["factor_U"][k])]
        rows.append(r)
    return head, rows


def mc_align_rows(results: dict) -> TableRows | None:
    """Alignment Monte Carlo: median factors and shares of draws, per group and method."""
    amc = results.get("alignment", {}).get("mc_stop_means")
    if not amc or not amc.get("groups"):
        return None
    head = ["comp.\nfrom", "method", "× RMS\nmedian", "% draws\n× RMS > 10",
            "% draws all\npos. > 10×", "× φU level\nmedian", "% draws\n× φU ≥ 50"]
    rows = []
    for g, per in amc["groups"].items():
        for m, s in per.items():
            if "error" in s:
                rows.append([f"Group {g}", short_label(m), s["error"], "", "", "", ""])
                continue
            rows.append([f"Group {g}", short_label(m), fmt_factor(s["median_factor_rms"]),
                         fmt_pct(s["share_factor_rms_above_10"]),
                         fmt_pct(s["share_all_positions_above_10"]),
                         fmt_factor(s.get("median_heading_level_median")),
                         fmt_pct(s.get("share_heading_level_median_at_least_50"))])
    return head, rows


def mc_align_pos_rows(results: dict) -> TableRows | None:
    """Alignment Monte Carlo: share of draws (%) above 10× at every Tab. 4 position."""
    amc = results.get("alignment", {}).get("mc_stop_means")
    if not amc or not amc.get("groups"):
        return None
    lev = set(results["alignment"]["level_positions"])
    P = len(results["alignment"]["positions_deg"])
    head = ["comp.\nfrom", "method"] + [f"pos\n{k}{'*' if k in lev else ''}"
                                        for k in range(1, P + 1)]
    rows = []
    for g, per in amc["groups"].items():
        for m, s in per.items():
            if "error" in s:
                continue
            rows.append([f"Group {g}", short_label(m)]
                        + [fmt_pct(v) for v in s["share_factor_total_above_10"]])
    return head, rows


def mc_align_runs_rows(results: dict) -> TableRows | None:
    """Alignment over the runs of the whole pipeline (``--runs``): medians and shares."""
    mc = results.get("alignment", {}).get("monte_carlo")
    if not mc:
        return None
    head = ["comp.\nfrom", "method", "runs", "% runs > 10×\n(worst pos.)",
            "median × φU\nat level pos."]
    rows = []
    lev = [k - 1 for k in results["alignment"]["level_positions"]]
    for g, per in mc.items():
        for m, s in per.items():
            frac = np.asarray(s["fraction_above_10"])
            k = int(np.argmin(frac))
            rows.append([f"Group {g}", short_label(m), s["runs"],
                         f"{fmt_pct(frac[k])} (pos {k + 1})",
                         " ".join(fmt_factor(s["median_factor_heading"][i]) for i in lev)])
    return head, rows


def mc_align_pos_runs_rows(results: dict) -> TableRows | None:
    """Median improvement factor per position over the runs of the whole pipeline."""
    mc = results.get("alignment", {}).get("monte_carlo")
    if not mc:
        return None
    P = len(results["alignment"]["positions_deg"])
    head = ["comp.\nfrom", "method"] + [f"median ×\npos {k}" for k in range(1, P + 1)]
    rows = []
    for g, per in mc.items():
        for m, s in per.items():
            rows.append([f"Group {g}", short_label(m)]
                        + [fmt_factor(v) for v in s["median_factor_total"]])
    return head, rows


def mc_runs_rows(results: dict, g: str, wide: bool = True) -> TableRows | None:
    """Over the runs of the whole pipeline (``--runs``): mean, RMS error and RMS / CRLB."""
    gr = results["groups"][g]
    mc = gr.get("monte_carlo")
    if not mc:
        return None
    n = len(gr["truth"]["accel_ug"])
    ms = [m for m in result_methods(results) if m in mc and "error" not in mc[m]]
    head = ["sensor", "unit"] + (["truth"] if wide else [])
    for m in ms:
        if wide:
            head += [f"{m} mean", "RMS err", "RMS/CRLB"]
        else:
            head += [f"{short_label(m)}\nRMS err", "\n/CRLB"]
    if wide:
        head += ["1σ CRLB", "1σ CRLB enc."]
    rows = []
    for kind, i in sensor_kinds(n):
        ka = "accel_ug" if kind == "accel" else "gyro_dph"
        r = [sensor_name(kind, i), unit_label(kind)]
        if wide:
            r.append(fmt_estimate(gr["truth"][ka][i], kind))
        for m in ms:
            s = mc[m]
            if wide:
                r.append(fmt_estimate(s[f"mean_{ka}"][i], kind))
            r.append(fmt_sig(s[f"rms_error_{ka}"][i]))
            rk = "rms_over_crlb_accel" if kind == "accel" else "rms_over_crlb_gyro"
            r.append(f"{s[rk][i]:.3f}" if rk in s else "-")
        if wide:
            r.append(fmt_sig(crlb_value(gr, kind, i)))
            r.append(fmt_sig(crlb_value(gr, kind, i, encoder=True)))
        rows.append(r)
    return head, rows


def align_summary_rows(results: dict) -> TableRows:
    """The alignment summary: per source of the compensation and method, the RMS attitude error
    without and with compensation and the improvement factors (the RMS one, the smallest one,
    and the heading's at the level positions: median and smallest)."""
    al = results["alignment"]
    head = ["comp.\nfrom", "method", "RMS |φ|\nnone", "RMS |φ|\ncomp.", "×\nRMS", "×\nmin",
            "× φU level\nmedian", "× φU level\nmin"]
    rows = []
    for g, per in al["summary"].items():
        for m, s in per.items():
            rows.append([f"Group {g}", method_label(m),
                         fmt_sig(s["rms_uncompensated_arcsec"]),
                         fmt_sig(s["rms_compensated_arcsec"]), fmt_factor(s["factor_rms"]),
                         fmt_factor(s["factor_total_min"]),
                         fmt_factor(s.get("factor_heading_level_median")),
                         fmt_factor(s.get("factor_heading_level_min"))])
    return head, rows
