"""The paper's claims, and the project's own checks, judged against the reproduction's numbers.

:func:`evaluate_claims` reads the plain-number results dictionary (``results.json``); a
claim about a noisy quantity is judged on the Monte Carlo of the stop means when there is one.
"""

from __future__ import annotations

import math

import numpy as np

from rrins_mj.studies.reproduce_format import (
    MC_SHARE,
    bound_ratios,
    fmt_draws,
    fmt_err,
    fmt_factor,
    fmt_pct,
    fmt_sig,
    mc_records,
    ratio_names,
    result_methods,
    sets_text,
)

__all__ = [
    "evaluate_claims",
]


def evaluate_claims(results: dict) -> list[dict]:
    """Check the paper's claims, and the project's own checks, against our numbers.

    A claim about a noisy quantity is judged on the Monte Carlo of the stop means
    (``mc_stop_means``, ``meta["mc_draws"]`` draws per group) when there is one; the single
    tabulated noise draw is reported beside it. Without the Monte Carlo the claims that a
    method sits at the bound are "untested".

    Returns
    -------
    list of dict
        ``id``, ``claim``, ``paper`` (what the paper reports), ``ours`` (what we get),
        ``reproduced`` (True, False, "partly" or "untested") and ``evidence`` (how it is
        judged).
    """
    c = _ClaimInputs(results)
    out = []
    if "paper" in c.methods:
        out += [_claim_gyro_4pct(c), _claim_accel_2pct(c), _claim_tab3_pattern(c)]
    out += [_claim_at_bound(c, m) for m in ("exact", "joint") if m in c.methods]
    if results.get("alignment"):
        out += [_claim_alignment_10x(c), _claim_heading_100x(c)]
    return out


class _ClaimInputs:
    """What the claim checks read from the results (one place for the shared lookups)."""

    def __init__(self, results: dict):
        self.results = results
        self.groups = results["groups"]
        self.tab3 = results["paper"]["tab3"]
        self.methods = result_methods(results)
        self.N = int(results["meta"].get("mc_draws") or 0)

    @staticmethod
    def pct(rec, kind):
        """|error| % of a method's record (None when it has none)."""
        if rec is None or "accel_error_pct" not in rec:
            return None
        return np.abs(np.asarray(rec["accel_error_pct" if kind == "accel" else
                                     "gyro_error_pct"]))

    def paper_pct(self, g, kind):
        """|error| % of the published Tab. 3 values of group g."""
        t = np.asarray(self.groups[g]["truth"]["accel_ug" if kind == "accel" else "gyro_dph"])
        v = np.asarray(self.tab3[g]["accel_ug" if kind == "accel" else "gyro_dph"])
        return np.abs(100 * (v - t) / t)


def _claim_gyro_4pct(c: _ClaimInputs) -> dict:
    """1. Gyro bias error within 4 % (paper method): the noise-free error, the share of Monte Carlo
    draws with all gyros within 4 % and the tabulated noise draw."""
    results = c.results
    groups = c.groups
    tab3 = c.tab3
    N = c.N
    pct = c.pct
    paper_pct = c.paper_pct
    def worst(kind, which):
        return {g: pct(gr[which].get("paper"), kind) for g, gr in groups.items()}

    nf_w, ny_w = worst("gyro", "noise_free"), worst("gyro", "methods")
    paper_w = {g: float(paper_pct(g, "gyro").max()) for g in groups if g in tab3}
    ok_nf = all(w is not None and w.max() <= 4.0 for w in nf_w.values())
    ok_ny = all(w is not None and w.max() <= 4.0 for w in ny_w.values())
    ours = ("max |error| noise off " + ", ".join(
        f"G{g} {fmt_sig(w.max())} %" for g, w in nf_w.items() if w is not None)
        + "; one noise draw " + ", ".join(
        f"G{g} {fmt_sig(w.max())} %" for g, w in ny_w.items() if w is not None))
    mcp = mc_records(results, "paper")
    if mcp:
        ok_mc = all(r["share_all_gyros_within_4pct"] >= MC_SHARE for r in mcp.values())
        ours += ("; all 4 gyros within 4 % in " + ", ".join(
            f"G{g} {fmt_draws(r['share_all_gyros_within_4pct'], N)}" for g, r in mcp.items())
            + " Monte Carlo draws")
        verdict = True if ok_nf and ok_mc else ("partly" if ok_nf or ok_mc else False)
        how = (f"reproduced when the noise-free error is within 4 % and all 4 gyros are "
               f"within 4 % in at least {100 * MC_SHARE:g} % of the Monte Carlo draws of "
               f"every group")
    else:
        verdict = True if ok_nf and ok_ny else ("partly" if ok_nf else False)
        how = "no Monte Carlo: judged on the noise-free run and the one noise draw"
    return {
        "id": "gyro_4pct", "claim": "gyro bias error within 4 % (paper method)",
        "paper": "max |error| " + ", ".join(f"G{g} {v:.1f} %" for g, v in paper_w.items()),
        "ours": ours, "reproduced": verdict,
        "evidence": "per-group maximum of |estimate - truth| / truth over the 4 gyros; "
                    + how,
    }


def _claim_accel_2pct(c: _ClaimInputs) -> dict:
    """2. Accelerometer bias error basically within 2 %: the paper's own Tab. 3 exceeds 2 % only in
    Group 3."""
    results = c.results
    groups = c.groups
    tab3 = c.tab3
    N = c.N
    pct = c.pct
    paper_pct = c.paper_pct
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
            if i not in paper_sets.get(g, []) and "accel_sigma_reported_ug" in rec:
                sig = 100 * rec["accel_sigma_reported_ug"][i - 1] / \
                    groups[g]["truth"]["accel_ug"][i - 1]
                extra.append(f"G{g} acc{i} {fmt_err(rec['accel_error_pct'][i - 1])} % with a "
                             f"noise std of {fmt_sig(sig)} %")
    ours = ("above 2 %: noise off " + sets_text(nf_sets) + "; one noise draw "
            + sets_text(ny_sets) + ("" if not extra else " (" + "; ".join(extra) + ")"))
    mcp = mc_records(results, "paper")
    if mcp:
        typical = {g: [i + 1 for i, s in enumerate(r["share_accel_above_2pct"]) if s > 0.5]
                   for g, r in mcp.items()}
        listed = []
        for g, r in mcp.items():
            items = [f"acc{i + 1} {fmt_draws(s, N)}"
                     for i, s in enumerate(r["share_accel_above_2pct"]) if s >= 0.05]
            listed.append(f"G{g} " + (", ".join(items) if items else "none"))
        ours += ("; Monte Carlo draws above 2 % (accelerometers above it in at least 5 % "
                 "of the draws): " + "; ".join(listed))
        same = all(typical[g] == paper_sets.get(g, typical[g]) for g in groups)
        sub = all(set(v) <= set(typical.get(g, [])) for g, v in paper_sets.items())
        verdict = True if same else ("partly" if sub else False)
        how = ("reproduced when the accelerometers above 2 % in more than half of the "
               "Monte Carlo draws are the paper's; 'partly' when they include the paper's")
    else:
        same_nf = all(nf_sets[g] == paper_sets.get(g, nf_sets[g]) for g in groups)
        same_ny = all(ny_sets[g] == paper_sets.get(g, ny_sets[g]) for g in groups)
        verdict = True if same_nf and same_ny else (
            "partly" if all(set(v) <= set(nf_sets.get(g, []))
                            for g, v in paper_sets.items()) else False)
        how = "no Monte Carlo: judged on the noise-free run and the one noise draw"
    return {
        "id": "accel_2pct",
        "claim": "accelerometer bias error basically within 2 % (paper method)",
        "paper": "above 2 %: " + sets_text(paper_sets),
        "ours": ours, "reproduced": verdict,
        "evidence": "accelerometers whose |error| exceeds 2 % per group; the paper's own "
                    "Tab. 3 exceeds it in Group 3 (acc3 -5.47 %, acc4 +4.39 %), hence "
                    "'basically'; an exceedance whose noise std is itself ~2 % is noise; "
                    + how,
    }


def _claim_tab3_pattern(c: _ClaimInputs) -> dict:
    """3. The pattern of Tab. 3: the published values against the noise-free paper method, in units
    of its own noise std."""
    groups = c.groups
    tab3 = c.tab3
    zmax, zwhere, rows, zs = 0.0, "", [], []
    for g, gr in groups.items():
        nf = gr["noise_free"].get("paper")
        if g not in tab3 or not nf or "accel_sigma_reported_ug" not in nf:
            continue
        for kind, ka, ks in (("acc", "accel_ug", "accel_sigma_reported_ug"),
                             ("gyro", "gyro_dph", "gyro_sigma_reported_dph")):
            z = (np.asarray(tab3[g][ka]) - np.asarray(nf[ka])) / np.asarray(nf[ks])
            zs += [(abs(v), f"G{g} {kind}{j + 1}") for j, v in enumerate(z)]
            i = int(np.argmax(np.abs(z)))
            if abs(z[i]) > zmax:
                zmax, zwhere = float(abs(z[i])), f"G{g} {kind}{i + 1}"
    nf3 = groups.get("3", {}).get("noise_free", {}).get("paper")
    g3_ok = False
    if nf3 and "accel_error_ug" in nf3:
        e = np.asarray(nf3["accel_error_ug"])
        worst2 = set(np.argsort(-np.abs(e))[:2].tolist())
        g3_ok = worst2 == {2, 3} and e[2] < 0 < e[3]
        rows.append(f"G3 with noise off: acc3 {fmt_err(e[2])}, acc4 {fmt_err(e[3])} µg (paper "
                    f"-16.42, +17.55 µg), the two largest errors: "
                    f"{'yes' if worst2 == {2, 3} else 'no'}")
    frac3 = float(np.mean([z <= 3.0 for z, _ in zs])) if zs else 0.0
    outl = [f"{w} {z:.2f}" for z, w in sorted(zs, reverse=True) if z > 3.0]
    rows.append(f"published Tab. 3 minus our noise-free paper method, in units of the "
                f"paper method's noise std: {sum(z <= 2 for z, _ in zs)}/{len(zs)} within "
                f"2σ, {sum(z <= 3 for z, _ in zs)}/{len(zs)} within 3σ, max |z| = "
                f"{zmax:.2f} ({zwhere})" + ("" if not outl else
                                             "; beyond 3σ: " + ", ".join(outl)))
    return {
        "id": "tab3_pattern",
        "claim": "the paper method reproduces Tab. 3 within the noise (which biases are "
                 "worst, and by how much); Group 3 acc3/acc4 are its deterministic "
                 "linearisation error",
        "paper": "G3: acc3 283.58, acc4 417.55 µg (truth 300, 400); other errors < 2 µg",
        "ours": "; ".join(rows),
        "reproduced": (True if zmax <= 3.0 else "partly" if frac3 >= 0.9 else False)
        if (rows and g3_ok) else False,
        "evidence": "z = (Tab. 3 - ours) / sigma, sigma the paper method's own noise std "
                    "(first-order propagation of the per-stop mean noise); |z| <= 3 over "
                    "all 24 values, and G3 acc3 < 0 < acc4 the two largest with noise off",
    }


def _claim_at_bound(c: _ClaimInputs, m: str) -> dict:
    """4. A method beyond the paper's beats it and sits at the bound (on the Monte Carlo)."""
    results = c.results
    groups = c.groups
    N = c.N
    worst_z = 0.0
    for gr in groups.values():
        rec = gr["methods"].get(m)
        crlb = gr.get("crlb_1sigma")
        if rec is None or "accel_error_ug" not in rec or not crlb:
            worst_z = math.inf
            continue
        z = np.r_[np.abs(rec["accel_error_ug"]) / np.asarray(crlb["accel_ug"]),
                  np.abs(rec["gyro_error_dph"]) / np.asarray(crlb["gyro_dph"])]
        worst_z = max(worst_z, float(z.max()))
    single = (f"one noise draw: max |error| / σ_CRLB = {worst_z:.2f} over all biases and "
              f"groups")
    runs_txt = ""
    rr = []
    for gr in groups.values():
        s = gr.get("monte_carlo", {}).get(m, {})
        if "rms_over_crlb_accel" in s:
            rr += list(s["rms_over_crlb_accel"]) + list(s["rms_over_crlb_gyro"])
    if rr:
        runs_txt = (f"; over {results['meta']['runs']} runs of the whole pipeline RMS / "
                    f"CRLB from {min(rr):.3f} to {max(rr):.3f}")
    mcm, mcp = mc_records(results, m), mc_records(results, "paper")
    if mcm and all("rms_over_crlb_accel" in r for r in mcm.values()):
        tol = results["meta"]["mc_tolerance"]
        allr = [(v, g, name) for g, r in mcm.items()
                for v, name in zip(bound_ratios(r), ratio_names(len(r["rms_over_crlb_accel"])),
                                   strict=True)]
        lo, hi = min(v for v, _, _ in allr), max(v for v, _, _ in allr)
        wv, wg, wn = max(allr, key=lambda t: abs(t[0] - 1.0))
        at = all(r["at_bound"] for r in mcm.values())
        beats = mcp is not None and all(
            "rms_over_crlb_accel" in mcp[g]
            and sum(v * v for v in bound_ratios(r)) < sum(v * v for v in bound_ratios(mcp[g]))
            for g, r in mcm.items())
        ours = (f"Monte Carlo, {N} draws per group: RMS error / CRLB from {lo:.3f} to "
                f"{hi:.3f}, farthest from 1 G{wg} {wn} {wv:.3f} ± "
                f"{wv / math.sqrt(2 * N):.3f}; "
                + ("every ratio within 1 ± " + f"{tol:.4f}" if at else
                   f"outside 1 ± {tol:.4f}: " + ", ".join(
                       f"G{g} {name} {v:.4f}" for v, g, name in allr
                       if abs(v - 1.0) > tol))
                + "; mean square error "
                + (("below" if beats else "NOT below") + " the paper method's in every "
                   "group. " if mcp else "not compared (the paper method did not run). ")
                + single[0].upper() + single[1:] + runs_txt)
        if mcp:
            verdict = True if at and beats else ("partly" if beats else False)
        else:
            verdict = "partly" if at else False
    else:
        ours = "no Monte Carlo (--mc-draws 0); " + single + runs_txt
        verdict = "untested"
    return {
        "id": f"{m}_at_bound",
        "claim": f"the {m} method beats the paper's and sits at the CRLB",
        "paper": "(beyond the paper)",
        "ours": ours, "reproduced": verdict,
        "evidence": ("rule: " + (results["meta"].get("mc_rule") or
                                 "needs the Monte Carlo of the stop means")
                     + "; 'beats': the sum over the 8 biases of (RMS / CRLB)² is below "
                       "the paper method's in every group; 'partly': it beats the paper "
                       "method but is not at the bound"),
    }


def _claim_alignment_10x(c: _ClaimInputs) -> dict:
    """5. Compensation improves the alignment by more than 10x, at every Tab. 4 position."""
    results = c.results
    N = c.N
    al = results["alignment"]
    amc = al.get("mc_stop_means")
    rms_ok, fails, lines = True, [], []
    for g, per in al["summary"].items():
        for m, sm in per.items():
            rms_ok &= sm["factor_rms"] > 10
            lines.append(f"G{g} {m} {fmt_factor(sm['factor_rms'])}x")
    for g, per in al["compensated"].items():
        for m, comp in per.items():
            for k, f in enumerate(comp["factor_total"]):
                if f <= 10:
                    fails.append(f"G{g} {m} pos {k + 1}: {fmt_factor(f)}x")
    t3 = []
    for skey, per in al.get("by_sensors_noise_free", {}).items():
        mins = [per[g]["tab3"]["factor_total_min"] for g in per if "tab3" in per[g]]
        if mins:
            t3.append(f"{'all 4' if skey == 'all' else 'sensors ' + ','.join(skey)}: "
                      f"min {fmt_factor(min(mins))}x")
    ours = ("one noise draw, RMS over the 8 positions: " + ", ".join(lines)
            + ". Positions at or below 10x (all 4 sensors): "
            + ("none" if not fails else "; ".join(fails))
            + ". With the paper's own Tab. 3 estimates, noise off, min over groups and "
              "positions: " + "; ".join(t3))
    mca = al.get("monte_carlo")
    if mca:
        worst = []
        for g, per in mca.items():
            for m, st in per.items():
                frac = np.asarray(st["fraction_above_10"])
                bad = [f"pos {k + 1} {fmt_pct(frac[k])} %" for k in np.flatnonzero(frac < 1)]
                if bad:
                    worst.append(f"G{g} {m}: " + ", ".join(bad))
        ours += (f". Over {results['meta']['runs']} runs of the whole pipeline, positions "
                 "not above 10x in every run (share of runs above): "
                 + ("none" if not worst else "; ".join(worst)))
    if amc and amc.get("groups"):
        rms_mc, short = True, []
        for g, per in amc["groups"].items():
            for m, st in per.items():
                if "error" in st:
                    rms_mc = False
                    continue
                rms_mc &= st["share_factor_rms_above_10"] >= MC_SHARE
                for k, s in enumerate(st["share_factor_total_above_10"]):
                    if s < MC_SHARE:
                        short.append(f"G{g} {m} pos {k + 1} {fmt_draws(s, N)}")
        ours += (f". Monte Carlo, {N} draws: RMS factor above 10x in at least "
                 f"{100 * MC_SHARE:g} % of the draws for every group and method: "
                 f"{'yes' if rms_mc else 'no'}; positions above 10x in fewer than "
                 f"{100 * MC_SHARE:g} % of the draws (draws above 10x): "
                 + ("none" if not short else "; ".join(short)))
        verdict = True if rms_mc and not short else ("partly" if rms_mc else False)
        how = (f"reproduced when, in at least {100 * MC_SHARE:g} % of the Monte Carlo "
               f"draws, the RMS factor and the factor at every position exceed 10x for "
               f"every group and method; 'partly' when only the RMS factor does")
    else:
        verdict = True if rms_ok and not fails else ("partly" if rms_ok else False)
        how = "no Monte Carlo: judged on the one noise draw"
    return {
        "id": "alignment_10x",
        "claim": "compensation improves the alignment by more than 10x (simulation); "
                 "checked at every Tab. 4 position, since one weak position is enough to "
                 "spoil an alignment",
        "paper": "> 10x",
        "ours": ours, "reproduced": verdict,
        "evidence": "factor = |phi_unc| / |phi_comp| (3-axis norm); with all 4 sensors "
                    "fused the common-mode bias cancels, so the uncompensated error is "
                    "small at some positions (Tab. 4 position 4: ~30 arcsec) and a 3-sensor "
                    "combination gives larger factors; " + how,
    }


def _claim_heading_100x(c: _ClaimInputs) -> dict:
    """6. About 100x better heading at the level positions."""
    results = c.results
    N = c.N
    al = results["alignment"]
    amc = al.get("mc_stop_means")
    lines, vals = [], []
    for g, per in al["summary"].items():
        for m, sm in per.items():
            if "factor_heading_level_median" in sm:
                vals.append((m, sm["factor_heading_level_median"]))
                lines.append(f"G{g} {m} {fmt_factor(sm['factor_heading_level_median'])}x")
    ours = (f"median heading factor at level positions {al['level_positions']}, one noise "
            f"draw: " + ", ".join(lines))
    if amc and amc.get("groups"):
        mvals, mlines = [], []
        for g, per in amc["groups"].items():
            for m, st in per.items():
                if "median_heading_level_median" in st:
                    mvals.append((m, st["median_heading_level_median"]))
                    mlines.append(f"G{g} {m} {fmt_factor(st['median_heading_level_median'])}x")
        ours += f"; median over {N} Monte Carlo draws: " + ", ".join(mlines)
        vals = mvals
        how = "judged on the Monte Carlo median"
    else:
        how = "no Monte Carlo: judged on the one noise draw"
    pv = [v for m, v in vals if m == "paper"]
    ov = [v for m, v in vals if m != "paper"]
    return {
        "id": "heading_100x",
        "claim": "about 100x better heading at the level positions (the paper's "
                 "experiment; checked here in simulation)",
        "paper": "~100x (experiment)",
        "ours": ours,
        "reproduced": True if vals and all(v >= 50 for _, v in vals) else
        ("partly" if (ov and all(v >= 50 for v in ov)) or (pv and max(pv) >= 50)
         else False),
        "evidence": "heading factor |phi_U,unc| / |phi_U,comp|, median over the level "
                    "positions; 'about 100x' read as >= 50x for every group and method; "
                    "'partly': only for the methods beyond the paper's; " + how,
    }
