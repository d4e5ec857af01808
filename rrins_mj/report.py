"""Tables, ``report.md`` and figures for :func:`rrins_mj.reproduce.reproduce`.

Everything here reads the plain-number results dictionary (the content of ``results.json``):
units are in the keys (``accel_1e-4g``, ``gyro_dph``, ``phi_arcsec``). The figures are
matplotlib Figure objects (no pyplot, the user's backend untouched) and are also given the
logs of the tabulated run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .plotting import save_figure, subplots

METHOD_LABELS = {"paper": "paper (linearised)", "exact": "exact", "joint": "joint ML",
                 "encoder": "encoder-aided†"}
METHOD_COLORS = {"none": "0.35", "paper": "tab:red", "exact": "tab:blue", "joint": "tab:green",
                 "encoder": "tab:purple"}
SHORT_LABELS = {"paper": "paper", "exact": "exact", "joint": "joint", "encoder": "encoder†",
                "tab3": "Tab. 3 values"}
AXES = ("E", "N", "U")
AXIS_TITLES = ("East (tilt)", "North (tilt)", "Up (heading)")


# ---------------------------------------------------------------------------- helpers
def _f(v, spec):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def _sig(v, digits=2):
    """Two significant digits, fixed or scientific as fits."""
    if v is None or not math.isfinite(v):
        return "-"
    if v == 0:
        return "0"
    e = math.floor(math.log10(abs(v)))
    if -4 <= e <= 3:
        return f"{v:.{max(digits - 1 - e, 0)}f}"
    return f"{v:.{digits - 1}e}"


def _factor(v):
    if v is None or not math.isfinite(v):
        return "-"
    if v >= 1e6:
        return "> 1e6"     # exact compensation (noise off): the ratio is meaningless
    if v >= 1e4:
        return f"{v:.1e}"
    if v >= 100:
        return f"{v:.0f}"
    return f"{v:.1f}"


def _methods(results):
    return [m for m in results["meta"]["methods"]]


def _sensor_rows(n):
    return [("accel", i) for i in range(n)] + [("gyro", i) for i in range(n)]


def _val(rec, kind, key_a, key_g, i):
    if rec is None or "error" in rec and isinstance(rec.get("error"), str):
        return None
    key = key_a if kind == "accel" else key_g
    v = rec.get(key)
    return None if v is None else v[i]


def _crlb_val(gr, kind, i, encoder=False):
    c = gr.get("crlb_1sigma_encoder" if encoder else "crlb_1sigma")
    if not c:
        return None
    return c["accel_1e-4g" if kind == "accel" else "gyro_dph"][i]


# ---------------------------------------------------------------------------- claims
def evaluate_claims(results: dict) -> list[dict]:
    """Check the paper's claims (and the issue's) against our numbers.

    Returns
    -------
    list of dict
        ``id``, ``claim``, ``paper`` (what the paper reports), ``ours`` (what we get),
        ``reproduced`` (True, False or "partly") and ``evidence`` (text).
    """
    out = []
    groups = results["groups"]
    tab3 = results["paper"]["tab3"]
    ms = _methods(results)

    def pct(rec, kind):
        if rec is None or "accel_error_pct" not in rec:
            return None
        return np.abs(np.asarray(rec["accel_error_pct" if kind == "accel" else
                                     "gyro_error_pct"]))

    def paper_pct(g, kind):
        t = np.asarray(groups[g]["truth"]["accel_1e-4g" if kind == "accel" else "gyro_dph"])
        v = np.asarray(tab3[g]["accel_1e-4g" if kind == "accel" else "gyro_dph"])
        return np.abs(100 * (v - t) / t)

    # 1. gyro within 4 %, judged on the noise-free run (the method's deterministic error) and
    #    on the noisy run (with the method's noise std beside any exceedance)
    if "paper" in ms:
        def worst(kind, which):
            return {g: pct(gr[which].get("paper"), kind) for g, gr in groups.items()}

        nf_w, ny_w = worst("gyro", "noise_free"), worst("gyro", "methods")
        paper_w = {g: float(paper_pct(g, "gyro").max()) for g in groups if g in tab3}
        ok_nf = all(w is not None and w.max() <= 4.0 for w in nf_w.values())
        ok_ny = all(w is not None and w.max() <= 4.0 for w in ny_w.values())
        out.append({
            "id": "gyro_4pct", "claim": "gyro bias error within 4 % (paper method)",
            "paper": "max |error| " + ", ".join(f"G{g} {v:.1f} %" for g, v in paper_w.items()),
            "ours": "max |error| noise off " + ", ".join(
                f"G{g} {w.max():.2f} %" for g, w in nf_w.items() if w is not None)
                    + "; with noise " + ", ".join(
                f"G{g} {w.max():.2f} %" for g, w in ny_w.items() if w is not None),
            "reproduced": True if ok_nf and ok_ny else ("partly" if ok_nf else False),
            "evidence": "per-group maximum of |estimate - truth| / truth over the 4 gyros",
        })
        # 2. accel basically within 2 %: the paper's own Tab. 3 exceeds 2 % only in Group 3
        def over(which):
            sets = {}
            for g, gr in groups.items():
                w = pct(gr[which].get("paper"), "accel")
                sets[g] = [] if w is None else [i + 1 for i in np.flatnonzero(w > 2.0)]
            return sets

        nf_sets, ny_sets = over("noise_free"), over("methods")
        paper_sets = {g: [i + 1 for i in np.flatnonzero(paper_pct(g, "accel") > 2.0)]
                      for g in groups if g in tab3}
        extra = []
        for g, s_ in ny_sets.items():
            rec = groups[g]["methods"].get("paper", {})
            for i in s_:
                if i not in paper_sets.get(g, []) and "accel_sigma_reported_1e-4g" in rec:
                    sig = 100 * rec["accel_sigma_reported_1e-4g"][i - 1] / \
                        groups[g]["truth"]["accel_1e-4g"][i - 1]
                    extra.append(f"G{g} acc{i} {rec['accel_error_pct'][i - 1]:+.2f} % with a "
                                 f"noise std of {sig:.1f} %")
        same_nf = all(nf_sets[g] == paper_sets.get(g, nf_sets[g]) for g in groups)
        same_ny = all(ny_sets[g] == paper_sets.get(g, ny_sets[g]) for g in groups)
        out.append({
            "id": "accel_2pct",
            "claim": "accelerometer bias error basically within 2 % (paper method)",
            "paper": "above 2 %: " + _sets_text(paper_sets),
            "ours": "above 2 %: noise off " + _sets_text(nf_sets) + "; with noise "
                    + _sets_text(ny_sets) + ("" if not extra else
                                             " (" + "; ".join(extra) + ")"),
            "reproduced": True if same_nf and same_ny else (
                "partly" if all(set(v) <= set(nf_sets.get(g, [])) for g, v in paper_sets.items())
                else False),
            "evidence": "accelerometers whose |error| exceeds 2 % per group; the paper's own "
                        "Tab. 3 exceeds it in Group 3 (acc3 -5.5 %, acc4 +4.4 %), hence "
                        "'basically'; an exceedance whose noise std is itself ~2 % is noise",
        })
        # 3. the pattern of Tab. 3: the published values against our noise-free paper method,
        #    in units of the paper method's own noise std (its propagated covariance)
        zmax, zwhere, rows, zs = 0.0, "", [], []
        for g, gr in groups.items():
            nf = gr["noise_free"].get("paper")
            if g not in tab3 or not nf or "accel_sigma_reported_1e-4g" not in nf:
                continue
            for kind, ka, ks in (("acc", "accel_1e-4g", "accel_sigma_reported_1e-4g"),
                                 ("gyro", "gyro_dph", "gyro_sigma_reported_dph")):
                z = (np.asarray(tab3[g][ka]) - np.asarray(nf[ka])) / np.asarray(nf[ks])
                zs += [(abs(v), f"G{g} {kind}{j + 1}") for j, v in enumerate(z)]
                i = int(np.argmax(np.abs(z)))
                if abs(z[i]) > zmax:
                    zmax, zwhere = float(abs(z[i])), f"G{g} {kind}{i + 1}"
        nf3 = groups.get("3", {}).get("noise_free", {}).get("paper")
        g3_ok = False
        if nf3 and "accel_error_1e-4g" in nf3:
            e = np.asarray(nf3["accel_error_1e-4g"])
            worst2 = set(np.argsort(-np.abs(e))[:2].tolist())
            g3_ok = worst2 == {2, 3} and e[2] < 0 < e[3]
            rows.append(f"G3 with noise off: acc3 {e[2]:+.4f}, acc4 {e[3]:+.4f} (paper "
                        f"-0.1642, +0.1755) 1e-4 g, the two largest errors: "
                        f"{'yes' if worst2 == {2, 3} else 'no'}")
        frac3 = float(np.mean([z <= 3.0 for z, _ in zs])) if zs else 0.0
        outl = [f"{w} {z:.1f}" for z, w in sorted(zs, reverse=True) if z > 3.0]
        rows.append(f"published Tab. 3 minus our noise-free paper method, in units of the "
                    f"paper method's noise std: {sum(z <= 2 for z, _ in zs)}/{len(zs)} within "
                    f"2σ, {sum(z <= 3 for z, _ in zs)}/{len(zs)} within 3σ, max |z| = "
                    f"{zmax:.2f} ({zwhere})" + ("" if not outl else
                                                 "; beyond 3σ: " + ", ".join(outl)))
        out.append({
            "id": "tab3_pattern",
            "claim": "the paper method reproduces Tab. 3 within the noise (which biases are "
                     "worst, and by how much); Group 3 acc3/acc4 are its deterministic "
                     "linearisation error",
            "paper": "G3: acc3 2.8358, acc4 4.1755 (truth 3, 4) 1e-4 g; other errors < 0.02",
            "ours": "; ".join(rows),
            "reproduced": (True if zmax <= 3.0 else "partly" if frac3 >= 0.9 else False)
            if (rows and g3_ok) else False,
            "evidence": "z = (Tab. 3 - ours) / sigma, sigma the paper method's own noise std "
                        "(first-order propagation of the per-stop mean noise); |z| <= 3 over "
                        "all 24 values, and G3 acc3 < 0 < acc4 the two largest with noise off",
        })
    # 4. exact and joint beat the paper and sit at the bound
    for m in ("exact", "joint"):
        if m not in ms:
            continue
        worst_z, beats = 0.0, True
        for gr in groups.values():
            rec = gr["methods"].get(m)
            c = gr.get("crlb_1sigma")
            if rec is None or "accel_error_1e-4g" not in rec or not c:
                worst_z = math.inf
                continue
            z = np.r_[np.abs(rec["accel_error_1e-4g"]) / np.asarray(c["accel_1e-4g"]),
                      np.abs(rec["gyro_error_dph"]) / np.asarray(c["gyro_dph"])]
            worst_z = max(worst_z, float(z.max()))
            p = gr["methods"].get("paper")
            if p and "accel_error_1e-4g" in p:
                beats &= (np.sum(np.square(rec["accel_error_1e-4g"]))
                          <= np.sum(np.square(p["accel_error_1e-4g"])))
        mc_txt = ""
        ratios = []
        for gr in groups.values():
            s = gr.get("monte_carlo", {}).get(m, {})
            if "rms_over_crlb_accel" in s:
                ratios += list(s["rms_over_crlb_accel"]) + list(s["rms_over_crlb_gyro"])
        if ratios:
            mc_txt = f"; over {results['meta']['runs']} runs RMS / CRLB in " \
                     f"[{min(ratios):.2f}, {max(ratios):.2f}]"
        out.append({
            "id": f"{m}_at_bound",
            "claim": f"the {m} method beats the paper's and sits at the CRLB",
            "paper": "(beyond the paper)",
            "ours": f"max |error| / sigma_CRLB = {worst_z:.2f} over all biases and groups; "
                    f"accel error {'below' if beats else 'NOT below'} the paper method's in "
                    f"every group" + mc_txt,
            "reproduced": bool(worst_z <= 3.5 and beats
                               and (not ratios or (min(ratios) > 0.5 and max(ratios) < 1.6))),
            "evidence": "single run: 3.5 sigma allowance over 24 biases; Monte Carlo when "
                        "--runs > 1",
        })
    # 5. alignment > 10x
    al = results.get("alignment")
    if al:
        rms_ok, fails, lines = True, [], []
        for g, per in al["summary"].items():
            for m, sm in per.items():
                rms_ok &= sm["factor_rms"] > 10
                lines.append(f"G{g} {m} {sm['factor_rms']:.0f}x")
        for g, per in al["compensated"].items():
            for m, c in per.items():
                for k, f in enumerate(c["factor_total"]):
                    if f <= 10:
                        fails.append(f"G{g} {m} pos {k + 1}: {f:.1f}x")
        t3 = []
        for skey, per in al.get("by_sensors_noise_free", {}).items():
            mins = [per[g]["tab3"]["factor_total_min"] for g in per if "tab3" in per[g]]
            if mins:
                t3.append(f"{'all 4' if skey == 'all' else 'sensors ' + ','.join(skey)}: "
                          f"min {min(mins):.1f}x")
        mc_txt = ""
        mca = al.get("monte_carlo")
        if mca:
            worst = []
            for g, per in mca.items():
                for m, st in per.items():
                    frac = np.asarray(st["fraction_above_10"])
                    bad = [f"pos {k + 1} {100 * frac[k]:.0f} %" for k in np.flatnonzero(frac < 1)]
                    if bad:
                        worst.append(f"G{g} {m}: " + ", ".join(bad))
            mc_txt = (f". Over {results['meta']['runs']} noise draws, positions not above 10x "
                      "in every draw (share of draws above): "
                      + ("none" if not worst else "; ".join(worst)))
        out.append({
            "id": "alignment_10x",
            "claim": "compensation improves the alignment by more than 10x (simulation); the "
                     "issue asks for it at every Tab. 4 position",
            "paper": "> 10x",
            "ours": "RMS over the 8 positions: " + ", ".join(lines)
                    + ". Positions at or below 10x (all 4 sensors): "
                    + ("none" if not fails else "; ".join(fails))
                    + ". With the paper's own Tab. 3 estimates, noise off, min over groups and "
                      "positions: " + "; ".join(t3) + mc_txt,
            "reproduced": True if rms_ok and not fails else ("partly" if rms_ok else False),
            "evidence": "factor = |phi_unc| / |phi_comp| (3-axis norm); with all 4 sensors "
                        "fused the common-mode bias cancels, so the uncompensated error is "
                        "small at some positions (Tab. 4 position 4: ~30 arcsec) and a 3-sensor "
                        "combination gives larger factors",
        })
        lines, vals = [], []
        for g, per in al["summary"].items():
            for m, sm in per.items():
                if "factor_heading_level_median" in sm:
                    vals.append((m, sm["factor_heading_level_median"]))
                    lines.append(f"G{g} {m} {sm['factor_heading_level_median']:.0f}x")
        pv = [v for m, v in vals if m == "paper"]
        ov = [v for m, v in vals if m != "paper"]
        out.append({
            "id": "heading_100x",
            "claim": "about 100x better heading at the level positions (the paper's "
                     "experiment; checked here in simulation)",
            "paper": "~100x (experiment)",
            "ours": f"median heading factor at level positions {al['level_positions']}: "
                    + ", ".join(lines),
            "reproduced": True if vals and all(v >= 50 for _, v in vals) else
            ("partly" if (ov and all(v >= 50 for v in ov)) or (pv and max(pv) >= 50)
             else False),
            "evidence": "heading factor |phi_U,unc| / |phi_U,comp|, median over the level "
                        "positions; 'about 100x' read as >= 50x",
        })
    return out


def _sets_text(sets):
    return ", ".join(f"G{g} " + ("none" if not s else "+".join(f"acc{i}" for i in s))
                     for g, s in sets.items())


# ---------------------------------------------------------------------------- tables
def tab3_rows(results: dict, group: str) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the Tab. 3-like table for one group (strings, report units)."""
    gr = results["groups"][group]
    tab3 = results["paper"]["tab3"].get(group)
    ms = _methods(results)
    n = len(gr["truth"]["accel_1e-4g"])
    head = ["sensor", "unit", "truth", "Tab. 3", "paper σ=0", "σ paper", "z Tab.3"]
    for m in ms:
        head += [SHORT_LABELS.get(m, m), "err %"]
    head += ["CRLB 1σ", "CRLB enc. 1σ"]
    rows = []
    for kind, i in _sensor_rows(n):
        ka = "accel_1e-4g" if kind == "accel" else "gyro_dph"
        ks = "accel_sigma_reported_1e-4g" if kind == "accel" else "gyro_sigma_reported_dph"
        spec = ".4f" if kind == "accel" else ".6f"
        unit = "1e-4 g" if kind == "accel" else "°/h"
        nf = gr["noise_free"].get("paper") or {}
        v_nf = _val(nf, kind, "accel_1e-4g", "gyro_dph", i)
        sig = nf.get(ks, [None] * n)[i] if ks in nf else None
        z = None
        if tab3 and v_nf is not None and sig:
            z = (tab3[ka][i] - v_nf) / sig
        r = [f"{'acc' if kind == 'accel' else 'gyro'}{i + 1}", unit,
             _f(gr["truth"][ka][i], ".4f"), _f(tab3[ka][i], ".4f") if tab3 else "-",
             _f(v_nf, spec), _sig(sig), _f(z, "+.2f")]
        for m in ms:
            rec = gr["methods"].get(m)
            r.append(_f(_val(rec, kind, "accel_1e-4g", "gyro_dph", i), spec))
            r.append(_f(_val(rec, kind, "accel_error_pct", "gyro_error_pct", i), "+.2f"))
        r.append(_sig(_crlb_val(gr, kind, i)))
        r.append(_sig(_crlb_val(gr, kind, i, encoder=True)))
        rows.append(r)
    return head, rows


TAB3_LEGEND = (
    "truth = simulated bias; Tab. 3 = the paper's published estimate; paper σ=0 = the paper's "
    "method on the same run with the noise switched off (its deterministic linearisation "
    "error); σ paper = that method's own noise std (first-order propagation); z Tab.3 = "
    "(Tab. 3 − paper σ=0) / σ paper; then the estimate and its error % of every method on the "
    "noisy run; CRLB 1σ = Cramér-Rao bound with every stop's attitude unknown; CRLB enc. = "
    "with encoder-known rotations (1″ encoder error). † beyond the paper.")


def sensors_rows(results: dict, noise_free: bool = False):
    """Min improvement factor over the positions per (group, source) and sensor set."""
    al = results["alignment"]
    by = al["by_sensors_noise_free" if noise_free else "by_sensors"]
    skeys = list(by)
    head = ["comp. from", "source"] + [("all 4 (H⁺)" if k == "all" else
                                        "sensors " + ",".join(k)) + " min ×" for k in skeys]
    rows = []
    for g in by[skeys[0]]:
        for m in by[skeys[0]][g]:
            r = [f"Group {g}", SHORT_LABELS.get(m, m)]
            for k in skeys:
                sm = by[k].get(g, {}).get(m)
                r.append(_factor(sm["factor_total_min"]) if sm else "-")
            rows.append(r)
    return head, rows


def align_rows(results: dict, group: str, methods=None):
    """Header and rows of the alignment table (phi in arcsec, factors) for one group."""
    al = results["alignment"]
    ms = methods or list(al["compensated"].get(group, {}))
    head = ["pos", "roll°", "pitch°", "head°", "none φE″", "φN″", "φU″"]
    for m in ms:
        head += [f"{m} φE″", "φN″", "φU″"]
    for m in ms:
        head += [f"{m} ×|φ|", "×φU"]
    rows = []
    for k, pos in enumerate(al["positions_deg"]):
        lev = "*" if (k + 1) in al["level_positions"] else ""
        r = [f"{k + 1}{lev}"] + [f"{x:g}" for x in pos]
        r += [_f(v, ".2f") for v in al["uncompensated"]["phi_arcsec"][k]]
        for m in ms:
            c = al["compensated"][group][m]
            r += [_f(v, ".3f") for v in c["phi_arcsec"][k]]
        for m in ms:
            c = al["compensated"][group][m]
            r += [_factor(c["factor_total"][k]), _factor(c["factor_U"][k])]
        rows.append(r)
    return head, rows


def _text_table(head, rows, title=None):
    w = [max(len(str(h)), *(len(str(r[j])) for r in rows)) for j, h in enumerate(head)]
    lines = [] if title is None else [title]
    lines.append("  ".join(str(h).rjust(w[j]) for j, h in enumerate(head)))
    lines.append("  ".join("-" * w[j] for j in range(len(head))))
    for r in rows:
        lines.append("  ".join(str(x).rjust(w[j]) for j, x in enumerate(r)))
    return "\n".join(lines)


def _cell(x):
    return str(x).replace("|", "\\|")


def _md_table(head, rows):
    lines = ["| " + " | ".join(_cell(h) for h in head) + " |",
             "|" + "|".join(["---"] * len(head)) + "|"]
    lines += ["| " + " | ".join(_cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def _mc_align_rows(results):
    mc = results.get("alignment", {}).get("monte_carlo")
    if not mc:
        return None
    head = ["comp. from", "method", "runs", "median × per position (1..8)",
            "share of runs > 10× (worst position)", "median ×φU at level positions"]
    lev = [k - 1 for k in results["alignment"]["level_positions"]]
    rows = []
    for g, per in mc.items():
        for m, s in per.items():
            frac = np.asarray(s["fraction_above_10"])
            k = int(np.argmin(frac))
            rows.append([f"Group {g}", SHORT_LABELS.get(m, m), s["runs"],
                         " ".join(_factor(v) for v in s["median_factor_total"]),
                         f"{100 * frac[k]:.0f} % (pos {k + 1})",
                         " ".join(_factor(s["median_factor_heading"][i]) for i in lev)])
    return head, rows


def _group_title(results, g):
    gr = results["groups"][g]
    pos = " -> ".join("[" + ", ".join(f"{x:g}" for x in p) + "]" for p in gr["positions_deg"])
    d = gr.get("pair_observability_D_over_cos3L")
    dtxt = "" if d is None else f"; pair observability D/cos³L = {d:+.3f}"
    return f"Group {g}: positions {pos} deg (roll, pitch, heading){dtxt}"


def _mc_rows(results, g):
    gr = results["groups"][g]
    mc = gr.get("monte_carlo")
    if not mc:
        return None
    n = len(gr["truth"]["accel_1e-4g"])
    ms = [m for m in _methods(results) if m in mc and "error" not in mc[m]]
    head = ["sensor", "unit", "truth"]
    for m in ms:
        head += [f"{m} mean", "RMS err", "RMS/CRLB"]
    head += ["1σ CRLB", "1σ CRLB enc."]
    rows = []
    for kind, i in _sensor_rows(n):
        ka = "accel_1e-4g" if kind == "accel" else "gyro_dph"
        spec = ".4f" if kind == "accel" else ".6f"
        r = [f"{'acc' if kind == 'accel' else 'gyro'}{i + 1}",
             "1e-4 g" if kind == "accel" else "°/h", _f(gr["truth"][ka][i], ".4f")]
        for m in ms:
            s = mc[m]
            r.append(_f(s[f"mean_{ka}"][i], spec))
            r.append(_sig(s[f"rms_error_{ka}"][i]))
            rk = "rms_over_crlb_accel" if kind == "accel" else "rms_over_crlb_gyro"
            r.append(_f(s[rk][i], ".2f") if rk in s else "-")
        r.append(_sig(_crlb_val(gr, kind, i)))
        r.append(_sig(_crlb_val(gr, kind, i, encoder=True)))
        rows.append(r)
    return head, rows


def _summary_rows(results):
    al = results["alignment"]
    head = ["comp. from", "method", "RMS |φ| none″", "RMS |φ| comp.″", "× RMS", "× min",
            "× φU level (median)", "× φU level (min)"]
    rows = []
    for g, per in al["summary"].items():
        for m, s in per.items():
            rows.append([f"Group {g}", METHOD_LABELS.get(m, m),
                         _f(s["rms_uncompensated_arcsec"], ".1f"),
                         _f(s["rms_compensated_arcsec"], ".3f"), _factor(s["factor_rms"]),
                         _factor(s["factor_total_min"]),
                         _factor(s.get("factor_heading_level_median")),
                         _factor(s.get("factor_heading_level_min"))])
    return head, rows


def _short(text, n=160):
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _verdict(v):
    return {True: "yes", False: "NO", "partly": "partly"}.get(v, str(v))


def text_report(results: dict) -> str:
    """The tables printed by ``rrins-mj reproduce``."""
    meta = results["meta"]
    out = ["rrins-mj reproduce: the paper's simulation (paper.md §4) through the MuJoCo gimbal",
           f"  g = {meta['g_unit_mps2']:g} m/s², L = 40°, ω_ie = 15.041 °/h; "
           f"{meta['dwell_s']:g} s per position at {meta['imu_rate_hz']:g} Hz "
           f"({meta['rate_assumption']}); seed {meta['seed']}, runs {meta['runs']}",
           "  noise: " + meta["noise_interpretation"],
           "  accel in 1e-4 g, gyro in °/h; err % = (estimate - truth) / truth; "
           "† = beyond the paper (encoder-aided)", ""]
    out.append("Tab. 3 columns: " + TAB3_LEGEND)
    out.append("")
    for g in results["groups"]:
        head, rows = tab3_rows(results, g)
        out.append(_text_table(head, rows, "Tab. 3 — " + _group_title(results, g)))
        for m, notes in results["groups"][g].get("warnings", {}).items():
            for note in notes:
                out.append(f"  note ({m}): {_short(note)}")
        mc = _mc_rows(results, g)
        if mc:
            out.append(_text_table(*mc, f"  Monte Carlo over {meta['runs']} noise draws"))
        out.append("")
    if "alignment" in results:
        al = results["alignment"]
        ms = [m for m in ("paper", "joint") if m in meta["methods"]]
        for g in al["compensated"]:
            head, rows = align_rows(results, g, ms)
            out.append(_text_table(
                head, rows, f"Tab. 4 alignment errors φ (arcsec), compensation from Group {g} "
                f"estimates; × = improvement factor; * = level position"))
            out.append("")
        out.append(_text_table(*_summary_rows(results), "Improvement factors, all methods "
                               "(all 4 sensors, H⁺)"))
        out.append("")
        out.append(_text_table(*sensors_rows(results), "Minimum improvement factor over the 8 "
                               "positions by sensors used in the alignment ('Tab. 3 values' = "
                               "compensation with the paper's published estimates)"))
        out.append("")
    out.append("Claims")
    for c in results.get("claims", []):
        out.append(f"  [{_verdict(c['reproduced']):>6}] {c['claim']}")
        out.append(f"           paper: {c['paper']}")
        out.append(f"           ours:  {c['ours']}")
    out.append(f"\nwall time {meta.get('wall_time_s', float('nan')):.1f} s")
    return "\n".join(out)


def markdown_report(results: dict) -> str:
    """``report.md``: the tables, the paper's numbers beside ours, the claims."""
    meta = results["meta"]
    L = ["# Reproduction of the paper's simulation (Zou et al. 2023, Tab. 2-4)", "",
         f"Generated by `{meta['command']}` (rrins-mj {meta['version']}) at "
         f"{meta['created_utc']}; wall time {meta.get('wall_time_s', float('nan')):.1f} s.", "",
         "## Set-up", "",
         "| quantity | value |", "|---|---|",
         f"| Earth | g = {meta['g_unit_mps2']:g} m/s², ω_ie = 15.041 °/h, L = 40° (paper) |",
         "| accelerometer biases | [1, 2, 3, 4] × 1e-4 g (paper) |",
         "| gyro biases | [0.01, 0.02, 0.03, 0.04] °/h (paper) |",
         "| white noise | σ_a = 5e-6 g, σ_g = 5e-3 °/h (paper), per-sample std (our reading) |",
         f"| IMU rate | {meta['imu_rate_hz']:g} Hz (**our assumption**: the paper states none) |",
         f"| data per position | {meta['dwell_s']:g} s (paper: 1 min) |",
         "| gimbal | MuJoCo 3-axis gimbal, physics slews with settling detection; stationary "
         "dwells in closed form (exact on a quiet base) |",
         f"| noise draws | {meta['runs']} (seed {meta['seed']}; {meta['seeding']}) |", "",
         "**Noise interpretation.** " + meta["noise_interpretation"], "",
         "**Methods.** `paper`: the paper's linearised per-combination solve, averaged over "
         "the 3 combinations that contain each device (paper.md §2). `exact`: the same "
         "invariant equations solved without dropping the quadratic terms. `joint`: all 8 "
         "biases from the least-squares body vectors plus parity, noise-weighted Gauss-Newton "
         "(paper.md §6.3). `encoder`†: also uses the gimbal encoders' relative rotations "
         "(beyond the paper). 1σ CRLB: paper.md §6.4 with the attitude of every stop unknown; "
         "'CRLB enc.' with the encoder-known rotations.", ""]
    L += ["## Claims", "", "| claim | paper | ours | reproduced |", "|---|---|---|---|"]
    for c in results.get("claims", []):
        L.append(f"| {_cell(c['claim'])} | {_cell(c['paper'])} | {_cell(c['ours'])} | "
                 f"**{_verdict(c['reproduced'])}** |")
    L += [""]
    L += ["## Tab. 3: zero-bias estimates", "",
          "Accelerometers in 1e-4 g, gyros in °/h; err % = (estimate − truth)/truth. "
          + TAB3_LEGEND, ""]
    for g in results["groups"]:
        L += [f"### {_group_title(results, g)}", ""]
        L += [_md_table(*tab3_rows(results, g)), ""]
        for m, notes in results["groups"][g].get("warnings", {}).items():
            for note in notes:
                L.append(f"*Note ({m}): {note}*")
                L.append("")
        gr = results["groups"][g]
        L.append(f"Slew time {', '.join(f'{t:.2f}' for t in gr['slew_time_s'])} s, "
                 f"settle time {', '.join(f'{t:.2f}' for t in gr['settle_time_s'])} s, "
                 f"{gr['samples_per_stop'][0]} samples per stop; std of one stop's mean "
                 f"{_sig(gr['mean_noise']['accel_1e-4g'][0])} × 1e-4 g and "
                 f"{_sig(gr['mean_noise']['gyro_dph'][0])} °/h.")
        L.append("")
        mc = _mc_rows(results, g)
        if mc:
            L += [f"Monte Carlo over {meta['runs']} noise draws:", "", _md_table(*mc), ""]
        for m, rec in gr["methods"].items():
            if "error" in rec:
                L.append(f"*{m}: {rec['error']}*")
        if gr.get("crlb_error"):
            L.append(f"*CRLB: {gr['crlb_error']}*")
        L.append("")
    if "alignment" in results:
        al = results["alignment"]
        L += ["## Tab. 4: alignment without and with compensation", "",
              "Analytic coarse alignment (paper.md §3, all 4 sensors by least squares) at the "
              "eight Tab. 4 positions, slewed on the MuJoCo gimbal in one schedule with the "
              "same sensor errors and its own noise draw. φ = (φ_E, φ_N, φ_U) in arcsec with "
              "C_est = (I − [φ×]) C_true; × = uncompensated / compensated (|φ| and φ_U); "
              f"* = level position ({al['level_definition']}).", ""]
        L += [_md_table(*_summary_rows(results)), ""]
        L += ["Minimum improvement factor over the 8 positions, by the sensors used in the "
              "alignment (all 4 by least squares, or one 3-sensor combination), including "
              "compensation with the paper's own published Tab. 3 estimates:", "",
              _md_table(*sensors_rows(results)), "",
              "The same with the noise switched off (bias estimates and alignment stops):", "",
              _md_table(*sensors_rows(results, noise_free=True)), ""]
        mca = _mc_align_rows(results)
        if mca:
            L += [f"Over {meta['runs']} noise draws (all 4 sensors):", "", _md_table(*mca), ""]
        for g in al["compensated"]:
            L += [f"### Compensation from Group {g}'s estimates", "",
                  _md_table(*align_rows(results, g)), ""]
    if results.get("figures"):
        L += ["## Figures", ""]
        for p in results["figures"]:
            name = Path(p).name
            L += [f"![{name}]({name})", ""]
    L += ["---", "† beyond the paper.", ""]
    return "\n".join(L)


# ---------------------------------------------------------------------------- figures
def write_figures(results: dict, out_dir, *, logs=None, align_log=None) -> list[str]:
    """Write the PNG figures; returns their paths.

    ``fig1_timeline_*.png``: joint angles and the 8 sensor outputs against time with the
    slew / settle / dwell phases shaded (one per group, one for the Tab. 4 schedule);
    ``fig2_bias_errors.png``: bias estimate minus truth with 1σ CRLB error bars, per method
    and group, beside the paper's Tab. 3; ``fig3_alignment.png``: |φ_E|, |φ_N|, |φ_U| per
    position without and with each method's compensation (log scale).
    """

    out_dir = Path(out_dir)
    paths = []
    g_unit = results["meta"]["g_unit_mps2"]
    for g, log in (logs or {}).items():
        p = out_dir / f"fig1_timeline_group{g}.png"
        timeline_figure(log, p, title=f"Group {g}: two-stop schedule on the MuJoCo gimbal",
                        g_unit=g_unit)
        paths.append(str(p))
    if align_log is not None:
        p = out_dir / "fig1_timeline_tab4.png"
        timeline_figure(align_log, p, title="Tab. 4 alignment schedule (8 positions)",
                        g_unit=g_unit)
        paths.append(str(p))
    p = out_dir / "fig2_bias_errors.png"
    bias_figure(results, p)
    paths.append(str(p))
    if "alignment" in results:
        p = out_dir / "fig3_alignment.png"
        alignment_figure(results, p)
        paths.append(str(p))
        p = out_dir / "fig4_improvement.png"
        improvement_figure(results, p)
        paths.append(str(p))
    return paths


def _shade(ax, segments):
    colors = {0: ("tab:orange", "slew"), 1: ("gold", "settle"), 2: ("tab:green", "dwell")}
    for s in segments:
        c, _ = colors[s["label"]]
        ax.axvspan(s["t0"], s["t1"], color=c, alpha=0.12 if s["label"] == 2 else 0.3, lw=0)


def timeline_figure(log, path, *, title="", g_unit=9.8):
    """Joint angles (deg), gyro outputs (deg/h, symlog) and accelerometer outputs (g)."""
    from matplotlib.patches import Patch

    from .units import DPH

    segs = log.segments()
    # every slew/settle sample, every 10th dwell sample: the dwell outputs are flat at this
    # scale (noise 5e-6 g, 5e-3 deg/h) and 50k-point lines only cost time
    lab = np.asarray(log.label)
    keep = (lab != 2) | (np.arange(len(lab)) % 10 == 0)
    keep[-1] = True
    t = np.asarray(log.t)[keep]
    fig, axs = subplots(3, 1, figsize=(11, 8.5), sharex=True,
                            gridspec_kw={"height_ratios": [1, 1.2, 1.2]})
    enc = np.degrees(np.asarray(log.encoder)[keep])
    names = ("outer (−heading)", "middle (pitch)", "inner (roll)")
    for j in range(3):
        axs[0].plot(t, enc[:, j], lw=1.4, ls=("-", "--", "-.")[j], label=names[j])
    axs[0].set_ylabel("joint angle (deg)")
    gyro = np.asarray(log.gyro)[keep] / DPH
    acc = np.asarray(log.accel)[keep] / g_unit
    n = gyro.shape[1]
    styles = ("-", "--", "-.", ":")  # overlapping outputs (e.g. Group 3's acc3 = acc4) stay
    for i in range(n):                # visible
        ls = styles[i % len(styles)]
        axs[1].plot(t, gyro[:, i], lw=1.0, ls=ls, label=f"gyro {i + 1}")
        axs[2].plot(t, acc[:, i], lw=1.0, ls=ls, label=f"accel {i + 1}")
    axs[1].set_yscale("symlog", linthresh=20.0, linscale=1.5)
    axs[1].set_ylabel("gyro output (°/h)\nsymlog, linear within ±20")
    axs[2].set_ylabel(f"accel output (g, g = {g_unit:g} m/s²)")
    axs[2].set_xlabel("time since start of the run (s)")
    for ax in axs:
        _shade(ax, segs)
        ax.grid(alpha=0.3)
    h, lab = axs[0].get_legend_handles_labels()
    phases = [Patch(color="tab:orange", alpha=0.3, label="slew"),
              Patch(color="gold", alpha=0.3, label="settle"),
              Patch(color="tab:green", alpha=0.12, label="dwell (data used)")]
    axs[0].legend(h + phases, lab + [p.get_label() for p in phases], loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axs[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axs[2].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    for s in segs:
        if s["label"] == 2:
            axs[0].text(0.5 * (s["t0"] + s["t1"]), 1.02, f"stop {s['stop'] + 1}",
                        transform=axs[0].get_xaxis_transform(), ha="center", fontsize=8)
    fig.suptitle(title + f" — {log.rate_hz:g} Hz", y=0.995)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return path


def bias_figure(results, path):
    """Estimate − truth per sensor, method and group with 1σ CRLB bars; paper's Tab. 3 too."""
    groups = list(results["groups"])
    ms = _methods(results)
    fig, axs = subplots(2, len(groups), figsize=(4.2 * len(groups) + 1.5, 7.5),
                            squeeze=False)
    tab3 = results["paper"]["tab3"]
    width = 0.8 / (len(ms) + 1)
    for c, g in enumerate(groups):
        gr = results["groups"][g]
        for r, (kind, ka, unit) in enumerate((("accel", "accel_1e-4g", "1e-4 g"),
                                              ("gyro", "gyro_dph", "°/h"))):
            ax = axs[r, c]
            truth = np.asarray(gr["truth"][ka])
            x = np.arange(1, len(truth) + 1)
            if g in tab3:
                ax.plot(x - 0.4 + width / 2, np.asarray(tab3[g][ka]) - truth, "kX", ms=8,
                        label="paper's published Tab. 3")
            nf = gr["noise_free"].get("paper", {})
            if "accel_error_1e-4g" in nf:
                e_nf = np.asarray(nf["accel_error_1e-4g" if kind == "accel"
                                     else "gyro_error_dph"])
                ax.plot(x - 0.4 + width * 1.5, e_nf, "D", mfc="none", mec="tab:red", ms=9,
                        mew=1.5, label="paper method, noise off")
            for k, m in enumerate(ms):
                rec = gr["methods"].get(m, {})
                if "accel_error_1e-4g" not in rec:
                    continue
                err = np.asarray(rec["accel_error_1e-4g" if kind == "accel"
                                     else "gyro_error_dph"])
                crlb = gr.get("crlb_1sigma_encoder" if m == "encoder" else "crlb_1sigma")
                yerr = None if not crlb else np.asarray(crlb[ka])
                ax.errorbar(x - 0.4 + width * (k + 1.5), err, yerr=yerr, fmt="o", ms=5,
                            capsize=3, color=METHOD_COLORS.get(m), label=METHOD_LABELS.get(m, m))
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xticks(x)
            ax.set_xticklabels([f"{'acc' if kind == 'accel' else 'gyro'}{i}" for i in x])
            ax.set_ylabel(f"estimate − truth ({unit})")
            ax.set_title(f"Group {g}: {'accelerometers' if kind == 'accel' else 'gyros'}",
                         fontsize=10)
            ax.grid(alpha=0.3)
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Bias estimation error per method and group (one noise draw; error bars: "
                 "1σ CRLB, encoder-aided: CRLB with encoders; 0 = truth)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return path


def alignment_figure(results, path):
    """|φ_E|, |φ_N|, |φ_U| per position, uncompensated and per method; rows = groups."""
    al = results["alignment"]
    groups = list(al["compensated"])
    unc = np.abs(np.asarray(al["uncompensated"]["phi_arcsec"]))
    P = unc.shape[0]
    x = np.arange(1, P + 1)
    fig, axs = subplots(len(groups), 3, figsize=(15, 3.2 * len(groups) + 1.0),
                            squeeze=False, sharex=True, sharey="col")
    for r, g in enumerate(groups):
        comp = al["compensated"][g]
        ms = list(comp)
        width = 0.8 / (len(ms) + 1)
        for c in range(3):
            ax = axs[r, c]
            ax.bar(x - 0.4 + width / 2, unc[:, c], width, color=METHOD_COLORS["none"],
                   label="no compensation")
            for k, m in enumerate(ms):
                v = np.abs(np.asarray(comp[m]["phi_arcsec"]))[:, c]
                ax.bar(x - 0.4 + width * (k + 1.5), np.maximum(v, 1e-4), width,
                       color=METHOD_COLORS.get(m), label=METHOD_LABELS.get(m, m))
            ax.set_yscale("log")
            ax.set_ylabel(f"|φ_{AXES[c]}| (arcsec)")
            ax.set_title(f"{AXIS_TITLES[c]} — compensation from Group {g}", fontsize=10)
            ax.grid(alpha=0.35, axis="y", which="major")
            ax.grid(alpha=0.1, axis="y", which="minor")
            ax.set_xticks(x)
            lev = set(al["level_positions"])
            ax.set_xticklabels([f"{i}{'*' if i in lev else ''}" for i in x])
    for ax in axs[-1]:
        ax.set_xlabel("Tab. 4 position (* = level)")
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Alignment error at the Tab. 4 positions without and with bias compensation "
                 "(all 4 sensors fused; one noise draw)")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    return path


def improvement_figure(results, path):
    """Improvement factor |phi_unc| / |phi_comp| per position, method and group (log), with
    the paper's 10x and the 100x lines; the paper's own Tab. 3 estimates as black ticks."""
    al = results["alignment"]
    groups = list(al["compensated"])
    fig, axs = subplots(1, len(groups), figsize=(5.0 * len(groups) + 1.5, 4.2),
                            squeeze=False, sharey=True)
    lev = set(al["level_positions"])
    for c, g in enumerate(groups):
        ax = axs[0, c]
        comp = al["compensated"][g]
        ms = list(comp)
        P = len(al["positions_deg"])
        x = np.arange(1, P + 1)
        width = 0.8 / len(ms)
        for k, m in enumerate(ms):
            ax.bar(x - 0.4 + width * (k + 0.5), comp[m]["factor_total"], width,
                   color=METHOD_COLORS.get(m), label=METHOD_LABELS.get(m, m))
        t3 = al.get("tab3_compensated", {}).get(g)
        if t3:
            ax.plot(x, t3["factor_total"], "k_", ms=22, mew=2.5,
                    label="paper's published Tab. 3 values")
        ax.axhline(10, color="k", ls="--", lw=1)
        ax.axhline(100, color="0.5", ls=":", lw=1)
        ax.set_yscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{i}{'*' if i in lev else ''}" for i in x])
        ax.set_xlabel("Tab. 4 position (* = level)")
        ax.set_title(f"compensation from Group {g}'s estimates", fontsize=10)
        ax.grid(alpha=0.3, axis="y", which="major")
    axs[0, 0].set_ylabel("improvement |φ_unc| / |φ_comp| (×)")
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Alignment improvement factor per Tab. 4 position (dashed: the paper's 10×; "
                 "dotted: 100×; all 4 sensors, one noise draw)")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    return path
