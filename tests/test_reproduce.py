"""`rrins-mj reproduce`: the paper's simulation end to end, against the paper and the theory.

One test runs the real default pipeline (3 groups, 60 s stops at 100 Hz, the 8 Tab. 4
positions, figures) once per session (about 20 s); the others use shorter stops, fewer
groups or the noise-free run, so the file stays well under a minute and a half.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from rrins_mj.reproduce import (
    PAPER_TAB3,
    alignment_scenario,
    dump_scenario,
    paper_scenario,
    register_reproduce,
    reproduce,
)
from rrins_mj.scenario import PAPER_ALIGN_POSITIONS, PAPER_GROUPS, load_scenario, scenario_from_dict

pytestmark = pytest.mark.filterwarnings("ignore::rrins_mj.exceptions.UnobservableScheduleWarning")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The real `rrins-mj reproduce` with its defaults (written to a temp dir)."""
    out = tmp_path_factory.mktemp("reproduce")
    res = reproduce(out=out, progress=False, echo=False)
    return res, out


@pytest.fixture(scope="module")
def mc_run():
    """30 noise draws of groups 1 and 3 (no alignment, no files)."""
    return reproduce(groups=(1, 3), runs=30, seed=7, align_positions=None, figures=False,
                     write=False, echo=False, progress=False)


# ------------------------------------------------------------------ scenario files
@pytest.mark.parametrize("group", sorted(PAPER_GROUPS))
def test_dump_scenario_round_trips(tmp_path, group):
    path = dump_scenario(tmp_path / "paper.toml", group)
    sc = load_scenario(path)
    ref = paper_scenario(group)
    assert [(s.roll_deg, s.pitch_deg, s.heading_deg, s.dwell_s) for s in sc.stops] == \
        [(*p, 60.0) for p in PAPER_GROUPS[group]]
    assert sc.imu_rate_hz == 100.0
    assert sc.earth == ref.earth
    assert sc.errors == ref.errors
    assert sc.to_dict() == {**ref.to_dict(), "name": sc.name}


def test_cli_dump_scenario_default_group_3(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="rrins-mj")
    register_reproduce(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["reproduce", "--dump-scenario", str(tmp_path / "s.toml")])
    assert args.func(args) == 0
    sc = load_scenario(tmp_path / "s.toml")
    assert [(s.roll_deg, s.pitch_deg, s.heading_deg) for s in sc.stops] == \
        [tuple(p) for p in PAPER_GROUPS[3]]
    assert "group 3" in capsys.readouterr().out


def test_cli_runs_short(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="rrins-mj")
    register_reproduce(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["reproduce", "--out", str(tmp_path), "--quiet", "--no-figures",
                              "--dwell-s", "5"])
    assert args.func(args) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["meta"]["dwell_s"] == 5.0
    assert (tmp_path / "report.md").exists()
    assert "Tab. 3" in capsys.readouterr().out


# ------------------------------------------------------------------ Tab. 3
def test_paper_method_linearisation_error_noise_off():
    """Group 3's acc3/acc4 errors are the paper method's deterministic linearisation error
    (paper.md §6.6): they remain with the noise off, match the published Tab. 3, and the
    exact and joint solutions remove them."""
    res = reproduce(groups=(3,), dwell_s=5.0, align_positions=None, figures=False,
                    write=False, echo=False, progress=False)
    nf = res["groups"]["3"]["noise_free"]
    e = np.asarray(nf["paper"]["accel_error_1e-4g"])
    assert -0.25 < e[2] < -0.15 and 0.15 < e[3] < 0.25          # paper: -0.164, +0.176
    assert np.all(np.abs(e[:2]) < 0.01)
    published = np.asarray(PAPER_TAB3[3][0]) - np.arange(1, 5)     # Tab. 3 errors
    assert np.all(np.abs(e[2:] - published[2:]) < 0.05)           # within the paper's noise
    for m in ("exact", "joint"):
        assert np.all(np.abs(nf[m]["accel_error_1e-4g"]) < 2e-3), m
        assert np.all(np.abs(nf[m]["gyro_error_dph"]) < 2e-6), m
    g = np.abs(np.asarray(nf["paper"]["gyro_error_pct"]))
    assert g.max() < 4.0                                           # paper: gyro within 4 %


def test_tab3_within_noise_of_the_published_values(default_run):
    """The published Tab. 3 lies within the paper method's noise of our noise-free result."""
    res, _ = default_run
    z = []
    for g in ("1", "2", "3"):
        nf = res["groups"][g]["noise_free"]["paper"]
        for ka, ks in (("accel_1e-4g", "accel_sigma_reported_1e-4g"),
                       ("gyro_dph", "gyro_sigma_reported_dph")):
            z += list((np.asarray(res["paper"]["tab3"][g][ka]) - np.asarray(nf[ka]))
                      / np.asarray(nf[ks]))
    z = np.abs(z)
    assert len(z) == 24
    assert np.mean(z <= 2.0) >= 0.8 and z.max() < 4.0


def test_exact_and_joint_sit_at_the_bound(mc_run):
    """Over 30 noise draws the exact and joint RMS errors equal the CRLB; the paper method's
    RMS in Group 3 is several times the bound (its deterministic error)."""
    for g in ("1", "3"):
        mc = mc_run["groups"][g]["monte_carlo"]
        for m in ("exact", "joint"):
            r = np.r_[mc[m]["rms_over_crlb_accel"], mc[m]["rms_over_crlb_gyro"]]
            assert np.all((r > 0.55) & (r < 1.6)), (g, m, r)
            assert 0.7 < np.mean(r ** 2) < 1.35, (g, m, r)
    p3 = mc_run["groups"]["3"]["monte_carlo"]["paper"]
    assert min(p3["rms_over_crlb_accel"][2:]) > 2.5
    j3 = mc_run["groups"]["3"]["monte_carlo"]["joint"]
    assert np.all(np.asarray(j3["rms_error_accel_1e-4g"]) <
                  np.asarray(p3["rms_error_accel_1e-4g"]) + 1e-12)


def test_seeding_is_reproducible():
    kw = dict(groups=(2,), dwell_s=5.0, runs=2, align_positions=None, figures=False,
              write=False, echo=False, progress=False)
    a, b, c = reproduce(seed=3, **kw), reproduce(seed=3, **kw), reproduce(seed=4, **kw)
    ka = a["groups"]["2"]["methods"]["joint"]["accel_1e-4g"]
    assert ka == b["groups"]["2"]["methods"]["joint"]["accel_1e-4g"]
    assert ka != c["groups"]["2"]["methods"]["joint"]["accel_1e-4g"]
    assert a["groups"]["2"]["monte_carlo"]["joint"]["runs_ok"] == 2


# ------------------------------------------------------------------ Tab. 4
def test_alignment_improves_at_every_position(default_run):
    res, _ = default_run
    al = res["alignment"]
    assert al["positions_deg"] == [list(p) for p in PAPER_ALIGN_POSITIONS]
    assert len(alignment_scenario().stops) == 8
    assert al["level_positions"] == [3, 5, 8]
    unc = np.linalg.norm(al["uncompensated"]["phi_arcsec"], axis=1)
    assert np.all(unc > 20.0)                     # uncompensated: tens to hundreds of arcsec
    # Tab. 4 position 4 ([160, 20, 80]) is the weak spot: its uncompensated error is small
    # (~30 arcsec, the 4-sensor fusion cancels most of the biases); over 50 noise draws its
    # exact/joint factor has a median of 16-20x and exceeds 10x in 78-96 % of the draws,
    # while every other position exceeds 10x in every draw (see the report).
    others = [k for k in range(8) if k != 3]
    for g in ("1", "2", "3"):
        for m in ("exact", "joint", "encoder"):
            c = al["compensated"][g][m]
            assert min(c["factor_total"][k] for k in others) > 10.0, (g, m)
            assert c["factor_total"][3] > 5.0, (g, m)
            lev = [c["factor_U"][k - 1] for k in al["level_positions"]]
            assert np.median(lev) > 50.0, (g, m, lev)   # ~100x in heading when level
        for m in ("paper", "exact", "joint", "encoder"):
            assert al["summary"][g][m]["factor_rms"] > 10.0, (g, m)   # > 10x overall


def test_all_four_sensor_alignment_finding(default_run):
    """Recorded finding: with all 4 sensors fused, even the paper's own Tab. 3 estimates
    improve Tab. 4 position 4 by less than 10x (its uncompensated error is small, ~30
    arcsec); with any 3-sensor combination every position improves by more than 10x."""
    res, _ = default_run
    by = res["alignment"]["by_sensors_noise_free"]
    assert by["all"]["3"]["tab3"]["factor_total_min"] < 10.0
    for skey in ("123", "124", "134", "234"):
        assert min(by[skey][g]["tab3"]["factor_total_min"] for g in ("1", "2", "3")) > 10.0


# ------------------------------------------------------------------ outputs
def test_outputs_written_and_self_describing(default_run):
    res, out = default_run
    names = {p.name for p in out.iterdir()}
    assert {"results.json", "report.md", "fig2_bias_errors.png", "fig3_alignment.png",
            "fig1_timeline_group1.png", "fig1_timeline_tab4.png"} <= names
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000
    disk = json.loads((out / "results.json").read_text())
    assert disk["meta"]["imu_rate_hz"] == 100.0
    assert "per-sample standard deviation" in disk["meta"]["noise_interpretation"]
    for g in ("1", "2", "3"):
        sc = scenario_from_dict(disk["groups"][g]["scenario"])
        assert [s.dwell_s for s in sc.stops] == [60.0, 60.0]
        assert disk["groups"][g]["crlb_1sigma"] is not None
        assert set(disk["groups"][g]["methods"]) == {"paper", "exact", "joint", "encoder"}
    scenario_from_dict(disk["alignment"]["scenario"])
    ids = {c["id"] for c in disk["claims"]}
    assert {"gyro_4pct", "accel_2pct", "tab3_pattern", "alignment_10x", "heading_100x"} <= ids
    md = (out / "report.md").read_text()
    for text in ("Tab. 3", "Tab. 4", "our assumption", "1e-4 g", "arcsec", "2.8358", "4.1755",
                 "fig3_alignment.png"):
        assert text in md, text
