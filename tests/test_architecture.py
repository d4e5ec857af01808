"""The rules of docs/architecture.md, checked on the source and by extending the package.

The import graph is read from the source by ``scripts/import_graph.py`` and the size limits by
``scripts/check_limits.py`` (no module is imported to build them). The extension tests add a
toy of each plug-in kind the way the document says (a bias estimator as one module file, an
alignment method, a calibration, a fault type, a base-motion term, a modulation schedule, a
command) and follow it to everything that reads its registry: the command line's choices and
help, the scenario files, the simulators, campaigns and reports. Each toy is registered by a
fixture that removes it afterwards, so no other test sees it.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import subprocess
import sys
import textwrap
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

import rrins_mj as rm
from rrins_mj.cli import build_parser, main
from rrins_mj.core.exceptions import ConfigurationError, ScenarioError
from rrins_mj.core.geometry import tetrahedron
from rrins_mj.core.units import DPH
from rrins_mj.estimation import bias, registry
from rrins_mj.estimation.align.moving import (
    ALIGN_METHODS,
    AlignMethod,
    AlignRequest,
    align_log,
    register_align_method,
    unregister_align_method,
)
from rrins_mj.estimation.align.result import AlignmentVerdict, MovingAlignment
from rrins_mj.estimation.nav.navigation import fuse_increments, navigate
from rrins_mj.estimation.nav.strapdown import attitude_std
from rrins_mj.estimation.observability import check_observability
from rrins_mj.io.scenario import load_scenario, scenario_from_dict
from rrins_mj.motion import base_motion as bm
from rrins_mj.motion import modulation as mod
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.faults import (
    FAULT_TYPES,
    FaultKind,
    OffsetFault,
    SensorFault,
    StudyCase,
    StudySize,
    TomlKey,
    fault_class,
    param,
    register_fault,
    unregister_fault,
)
from rrins_mj.sensors.model import SensorErrorModel
from rrins_mj.sim.kinematic import kinematic_log
from rrins_mj.sim.modulated import modulation_increments
from rrins_mj.studies.calibrations import (
    CALIBRATIONS,
    Calibration,
    CalibrationRun,
    register_calibration,
    unregister_calibration,
)
from rrins_mj.studies.drift import drift_runs

ROOT = Path(__file__).resolve().parents[1]


def _load_graph_tool():
    spec = importlib.util.spec_from_file_location("import_graph",
                                                  ROOT / "scripts" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def graph():
    tool = _load_graph_tool()
    return tool, tool.build(ROOT)


# ------------------------------------------------------------------------------ the graph
def test_no_import_cycles(graph):
    _, g = graph
    assert g.cycles() == []


def test_no_module_imports_the_package_init(graph):
    _, g = graph
    assert [m for m, v in g.edges.items() if "rrins_mj" in v] == []


def test_argparse_only_in_the_cli(graph):
    _, g = graph
    users = {m for m, ext in g.external.items() if "argparse" in ext}
    assert users and all(m.startswith("rrins_mj.cli") for m in users), users


def test_imports_inside_functions_guard_heavy_or_optional_ones(graph):
    tool, g = graph
    for name, targets in g.inner.items():
        assert targets <= tool.HEAVY_MODULES, (name, targets - tool.HEAVY_MODULES)
    for name, ext in g.inner_external.items():
        assert ext <= tool.HEAVY_EXTERNAL, (name, ext - tool.HEAVY_EXTERNAL)


def test_import_loads_no_heavy_package():
    # `import rrins_mj` stays light: SciPy, MuJoCo, matplotlib, h5py and pandas load on first use
    code = ("import sys, rrins_mj; print(','.join(m for m in ('scipy', 'mujoco', 'matplotlib', "
            "'h5py', 'PIL', 'pandas') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == ""


def test_layers(graph):
    # a module imports only from its own layer and the ones below it (docs/architecture.md)
    tool, g = graph
    assert tool.upward_imports(g) == []
    assert {tool.layer(m) for m in g.modules} == set(tool.LAYERS) | {"facade"}


def test_mujoco_only_in_sim_physics(graph):
    tool, g = graph
    users = tool.mujoco_importers(g)
    assert users and all(m.startswith("rrins_mj.sim.physics.") for m in users), users
    for name in g.modules:
        if tool.layer(name) == "estimation":
            # arrays in, arrays out: nothing it reaches imports MuJoCo or the simulators
            reach = g.reaches(name) | {name}
            assert not any("mujoco" in g.external.get(r, ()) for r in reach), name
            assert not {tool.layer(r) for r in reach} - {"core", "sensors", "motion", "io",
                                                         "estimation"}, name


def test_core_imports_nothing_of_the_package(graph):
    tool, g = graph
    for name in g.modules:
        if tool.layer(name) == "core":
            assert {tool.layer(t) for t in g.edges.get(name, ())} <= {"core"}, name


def test_size_limits_print_and_return_types():
    # no module over 800 lines, no function over 150 lines or 14 parameters, no print()
    # outside the CLI, a return type on every public function (scripts/check_limits.py)
    spec = importlib.util.spec_from_file_location("check_limits",
                                                  ROOT / "scripts" / "check_limits.py")
    tool = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = tool
    spec.loader.exec_module(tool)
    assert tool.breaches(ROOT) == []


def test_the_document_names_every_registered_plugin():
    # docs/architecture.md's table of plug-in kinds lists what each registry holds
    from rrins_mj.cli import COMMANDS
    from rrins_mj.estimation.align.moving import ALIGN_METHODS
    from rrins_mj.sensors.faults import fault_types
    from rrins_mj.studies.calibrations import CALIBRATIONS

    text = (ROOT / "docs" / "architecture.md").read_text()
    kinds = {"bias estimator": registry.names(), "alignment method": tuple(ALIGN_METHODS),
             "fault type": fault_types(), "base-motion term": tuple(bm.TERM_TYPES),
             "modulation schedule": mod.schedule_names(),
             "calibration before navigation": tuple(CALIBRATIONS)}
    for kind, names in kinds.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| {kind} ("))
        assert f"({len(names)}: {', '.join(names)})" in row, (kind, names, row)
    assert f"| command ({len(COMMANDS)})" in text


def test_the_floor_plan_names_every_module_of_each_layer(graph):
    # docs/architecture.md's floor plan: each layer's row names its modules and sub-folders
    tool, _ = graph
    rows = {line.split("|")[1].strip(): line
            for line in (ROOT / "docs" / "architecture.md").read_text().splitlines()
            if line.startswith("| ") and line.split("|")[1].strip() in tool.LAYERS}
    for layer in tool.LAYERS:
        if layer == "cli":                       # "one module per command": the COMMANDS
            continue
        folder = ROOT / "rrins_mj" / layer
        names = [f"`{f.stem}" for f in folder.glob("*.py") if not f.stem.startswith("_")]
        names += [f"{d.name}/" for d in folder.iterdir() if (d / "__init__.py").exists()]
        missing = [n for n in names if not any(f"{n}{end}" in rows[layer]
                                               for end in ("`", ".", "/", " ", ":"))]
        assert not missing, (layer, missing)


# ------------------------------------------------------------------------------ extending
def _toy_fit(data):
    """A registered copy of the joint estimator under another name."""
    return registry.get("joint").fit(data)


@pytest.fixture
def toy_estimator():
    est = registry.Estimator("toy", "toy ML", "toy", "a copy of joint, for the test",
                             _toy_fit, registry.get("joint").fit_batch, color="k")
    registry.register(est)
    yield est
    registry.unregister("toy")


def test_a_registered_estimator_is_everywhere(toy_estimator, capsys):
    sc = rm.Scenario.paper(3)
    f, w = bias.stationary_means(np.stack([s.dcm for s in sc.stops]), sc.earth,
                                 accel_bias=1e-3, gyro_bias=1e-7)
    a = rm.estimate_biases(f, w, earth=sc.earth, method="toy")
    b = rm.estimate_biases(f, w, earth=sc.earth, method="joint")
    assert a.method == "toy" and np.array_equal(a.as_vector(), b.as_vector())
    batch = bias.estimate_biases_batch(f[None], w[None], earth=sc.earth, method="toy")
    np.testing.assert_array_equal(batch["accel"][0], b.accel)
    assert check_observability(np.stack([s.dcm for s in sc.stops]), earth=sc.earth,
                               method="toy").status == "ok"
    # the CLI's choices and help, the reports' labels
    from rrins_mj.cli import build_parser
    from rrins_mj.studies import reproduce_format

    with pytest.raises(SystemExit):
        build_parser().parse_args(["estimate", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "{paper,exact,joint,encoder,toy,all}" in help_text
    assert "toy: a copy of joint" in help_text
    assert reproduce_format.method_label("toy") == "toy ML"
    assert reproduce_format.method_color("toy") == "k"
    # campaigns: the run metrics and the summary order
    from rrins_mj.studies import metrics

    log = rm.simulate(sc, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        values = metrics.evaluate_run(log, sc)
    assert "toy.accel_err_ug.1" in values
    assert values["toy.accel_err_ug.1"] == values["joint.accel_err_ug.1"]


def test_registry_refuses_bad_names():
    joint = registry.get("joint")
    assert registry.register(joint) is joint          # the same estimator again: no change
    with pytest.raises(ConfigurationError, match="already registered"):
        registry.register(dataclasses.replace(joint, label="another joint"))
    with pytest.raises(ConfigurationError, match="'all'"):
        registry.register(dataclasses.replace(joint, name="all"))
    with pytest.raises(ConfigurationError, match="unknown method 'nope'"):
        registry.get("nope")


class _RecordingBase(rm.MovingBase):
    """A base that is declared moving but stands still: the drive asks it for the base
    joints' setpoints before every stretch of stepping, and the numbers must be those of a
    still base."""

    def __init__(self):
        super().__init__([rm.Sway("x", 0.0, 10.0)])
        self.times = []

    def setpoints(self, t):
        self.times.append(np.asarray(t).copy())
        return super().setpoints(t)


def test_the_base_motion_seam():
    from rrins_mj.sim.physics.platform import Platform

    base = _RecordingBase()
    moving = Platform(base_motion=base)
    still = Platform()
    assert moving.model.njnt == still.model.njnt + 6      # the six driven base joints
    base.times.clear()                                   # (reset reads the start pose)
    for p in (moving, still):
        p.slew_to(0.0, 0.0, 90.0)
    assert base.times and base.times[0][0] == 0.0
    assert np.allclose(np.diff(base.times[0]), moving.timestep)
    n_calls = len(base.times)
    seg_m = moving.dwell(1.0)                      # "closed", but the base moves: stepped
    seg_s = still.dwell(1.0)
    assert len(base.times) > n_calls and not seg_m.stationary and seg_s.stationary
    assert base.times[-1][0] == pytest.approx(moving.time - 1.0, abs=1e-12)
    # the base does not actually move, so the stepped dwell reads the closed form at the
    # attitude where the (braked) gimbal stopped
    # (after the brake's first 50 ms)
    f1, w1 = moving.ideal_stationary(seg_m.C_bn[-1])
    np.testing.assert_allclose(seg_m.f_b[5:], np.broadcast_to(f1, seg_m.f_b[5:].shape),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(seg_m.omega_b[5:], np.broadcast_to(w1, seg_m.omega_b[5:].shape),
                               rtol=0, atol=2e-11)
    # a scenario carries it to the platform, and the dwells are then stepped
    sc = rm.Scenario.paper(3, dwell_s=1.0).replace(base_motion=_RecordingBase())
    assert sc.moving_base and sc.effective_dwell_mode == "physics"
    from rrins_mj.sim.simulate import make_platform

    assert make_platform(sc).base_motion is sc.base_motion
    with pytest.raises(ConfigurationError, match="BaseMotion"):
        Platform(base_motion="sway")


def test_adding_a_command_is_one_module_and_one_name(monkeypatch, tmp_path, capsys):
    from rrins_mj import cli

    pkg = tmp_path / "extra_cmd"
    pkg.mkdir()
    (pkg / "hello.py").write_text(
        "def register(sub):\n"
        "    p = sub.add_parser('hello', help='say hello')\n"
        "    p.set_defaults(func=run)\n\n"
        "def run(args):\n"
        "    print('hello')\n"
        "    return 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    real = importlib.import_module

    def import_module(name, package=None):
        if name == ".hello" and package == cli.__name__:
            return real("extra_cmd.hello")
        return real(name, package)

    monkeypatch.setattr(cli.importlib, "import_module", import_module)
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "hello"))
    assert cli.main(["hello"]) == 0
    assert capsys.readouterr().out == "hello\n"
    sys.modules.pop("extra_cmd.hello", None)


# ------------------------------------------------------ plug-ins: bias estimators (one file each)
# A bias estimator added as ONE module file reaches every consumer of the registry.
#
# The toy module is written into a temporary directory that is put on the path of
# :mod:`rrins_mj.estimation.bias` (where a contributor would add ``<name>.py``), and the
# package's own discovery (:func:`rrins_mj.estimation.bias.load_estimators`) imports it; the
# fixture restores the registry and the module table afterwards, so other tests never see it.
# tests/test_architecture.py covers the reports' labels and the observability check; this file
# adds the discovery, the CLI's parse of ``--method``, the batch estimator and a campaign.
NAME = "toyfile"

TOY_MODULE = f'''
"""A toy estimator: the joint maximum-likelihood estimate under another name."""

from rrins_mj.estimation import registry
from rrins_mj.estimation.bias import joint


def fit(data):
    return joint.fit(data)


def fit_batch(data):
    return joint.fit_batch(data)


registry.register(registry.Estimator(
    "{NAME}", "toy (one file)", "toy", "a copy of joint in one module, for the test",
    fit, fit_batch, color="k"))
'''


@pytest.fixture
def toy_module(tmp_path, monkeypatch):
    (tmp_path / f"{NAME}.py").write_text(textwrap.dedent(TOY_MODULE))
    monkeypatch.setattr(bias, "__path__", [*bias.__path__, str(tmp_path)])
    module = f"{bias.__name__}.{NAME}"
    yield module
    registry.unregister(NAME)
    sys.modules.pop(module, None)


@pytest.fixture(scope="module")
def scenario():
    return rm.Scenario.paper(3, dwell_s=5.0, seed=20261223, layout="tetrahedron")


def test_the_module_is_discovered_and_registers_itself(toy_module):
    assert NAME not in registry.names()
    assert NAME in bias.estimator_modules()
    names = bias.load_estimators()
    assert names[:3] == bias.BUILT_IN and NAME in names
    assert registry.names()[-1] == NAME and toy_module in sys.modules
    # the built-in order (the CLI's and the reports') is kept
    assert registry.names()[:4] == ("paper", "exact", "joint", "encoder")


def test_it_is_a_choice_of_the_cli(toy_module, capsys):
    bias.load_estimators()
    from rrins_mj.cli import build_parser

    args = build_parser().parse_args(["estimate", "log.npz", "--method", NAME])
    assert args.method == NAME
    with pytest.raises(SystemExit):
        build_parser().parse_args(["estimate", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"{NAME}: a copy of joint in one module" in help_text


def test_it_estimates_one_and_many_data_sets(toy_module, scenario):
    bias.load_estimators()
    C = np.stack([s.dcm for s in scenario.stops])
    f, w = bias.stationary_means(C, scenario.earth, accel_bias=1e-3, gyro_bias=1e-7)
    a = rm.estimate_biases(f, w, earth=scenario.earth, method=NAME)
    b = rm.estimate_biases(f, w, earth=scenario.earth, method="joint")
    assert a.method == NAME and np.array_equal(a.as_vector(), b.as_vector())
    assert a.trusted == b.trusted and a.consistency == b.consistency
    rng = np.random.default_rng(1)
    noise = (1e-5, 1e-8)
    F, W = bias.stationary_means(C, scenario.earth, accel_bias=1e-3, gyro_bias=1e-7,
                                 noise=noise, rng=rng, n_runs=3)
    x = bias.estimate_biases_batch(F, W, earth=scenario.earth, method=NAME, noise=noise)
    y = bias.estimate_biases_batch(F, W, earth=scenario.earth, method="joint", noise=noise)
    np.testing.assert_array_equal(x["accel"], y["accel"])
    np.testing.assert_array_equal(x["gyro"], y["gyro"])


def test_it_reaches_a_campaign_and_its_metrics(toy_module, scenario):
    bias.load_estimators()
    from rrins_mj.studies.campaign import run_campaign

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_campaign(scenario, 2, jobs=1, progress=False, plots=False)
    assert NAME in result.methods()
    for run in range(2):
        values = result.run_values(run)
        assert values[f"{NAME}.unobservable"] == 0.0
        for s in range(1, 5):
            assert values[f"{NAME}.accel_err_ug.{s}"] == values[f"joint.accel_err_ug.{s}"]
            assert values[f"{NAME}.gyro_err_dph.{s}"] == values[f"joint.gyro_err_dph.{s}"]
        assert values[f"{NAME}.trusted"] == values["joint.trusted"]
    assert f"{NAME}.accel_err_ug.1" in result.summary
    assert any(line.split()[:1] == [NAME] for line in result.table().splitlines())


# --------------------------------------------------- plug-ins: alignment methods and calibrations
# Plug-ins of the alignment and navigation area: a toy alignment method and a toy bias
# calibration, registered for one test each, reach the command line (choices and --help), the
# library's entry points and the commands' runs.
EARTH = rm.Earth.paper()


def _toy_align(log, req: AlignRequest) -> MovingAlignment:
    """The mean of the log's true attitude, with a fixed 1 mrad 1-sigma."""
    C = np.asarray(log.C_bn[-1], float)
    cov = np.eye(3) * 1e-6
    t = float(log.t[-1])
    return MovingAlignment("toy", t, C, cov, np.array([t]), C[None],
                           attitude_std(C, cov)[None],
                           covariance_note="a toy's fixed 1 mrad",
                           verdict=AlignmentVerdict(trusted=True))


@pytest.fixture
def toy_method():
    m = register_align_method(AlignMethod("toy", "the toy method: the log's true attitude",
                                          _toy_align, label="toy alignment"))
    yield m
    unregister_align_method("toy")
    assert "toy" not in ALIGN_METHODS


def _subparser(parser, name):
    for action in parser._actions:
        if hasattr(action, "choices") and isinstance(action.choices, dict) \
                and name in action.choices:
            return action.choices[name]
    raise AssertionError(name)


def _option(sub, flag):
    return next(a for a in sub._actions if flag in a.option_strings)


def test_toy_alignment_method_reaches_the_command_and_align_log(toy_method, tmp_path, capsys):
    sub = _subparser(build_parser(), "align")
    opt = _option(sub, "--method")
    assert "toy" in opt.choices and "stops" in opt.choices
    assert "the toy method: the log's true attitude" in " ".join(sub.format_help().split())
    log = rm.kinematic_log(None, duration_s=20.0, earth=EARTH, errors=rm.SensorErrors.paper(),
                           rng=1)
    res = align_log(log, earth=EARTH, method="toy")
    assert res.method == "toy" and np.array_equal(res.dcm, log.C_bn[-1])
    path = tmp_path / "log.npz"
    log.save(path)
    out = tmp_path / "toy.json"
    rc = main(["align", str(path), "--method", "toy", "--earth", "paper", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "method toy: toy alignment" in text
    d = json.loads(out.read_text())
    assert d["method"] == "toy" and d["trusted"] is True
    np.testing.assert_allclose(d["dcm_bn"], log.C_bn[-1])


def test_unknown_alignment_method_is_refused():
    log = rm.kinematic_log(None, duration_s=20.0, earth=EARTH, rng=1)
    with pytest.raises(rm.ConfigurationError,
                       match="unknown alignment method .toy.; choose one of: static, inertial"):
        align_log(log, earth=EARTH, method="toy")


def _toy_biases(run: CalibrationRun):
    """The true biases of the run's calibration log (a perfect calibration)."""
    e = run.log.meta["errors"]
    n = run.scenario.layout.n
    return (np.broadcast_to(np.asarray(e["accel_bias"], float), (n,)).copy(),
            np.broadcast_to(np.asarray(e["gyro_bias"], float), (n,)).copy())


@pytest.fixture
def toy_calibration():
    c = register_calibration(Calibration("toy", "the toy calibration: the true biases",
                                         _toy_biases))
    yield c
    unregister_calibration("toy")
    assert "toy" not in CALIBRATIONS


@pytest.mark.filterwarnings("ignore")
def test_toy_calibration_reaches_the_command_and_the_drift_study(toy_calibration):
    sub = _subparser(build_parser(), "navigate")
    opt = _option(sub, "--calibration")
    assert "toy" in opt.choices and "kf" in opt.choices
    assert "the toy calibration: the true biases" in " ".join(sub.format_help().split())
    sc = load_scenario("examples/paper-group-1.toml")
    res = drift_runs(sc, duration_s=60.0, calibrations=("none", "toy"), init="truth",
                     runs=1, seed=3)
    err = {c: float(np.hypot(*res[f"none/{c}"]["pos_err_m"][0, -1, :2]))
           for c in ("none", "toy")}
    assert err["toy"] < err["none"]


# -------------------------------------------------------------------------- plug-ins: fault types
# A toy fault type registered from outside the package reaches every consumer of the fault
# registry: SensorFault, the error model, SensorFault.apply, the scenario TOML and fdi-study.
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "fault-gyro-step.toml"
RATE = 100.0
DT = 1.0 / RATE
H = tetrahedron().H
F_B = np.tile([0.0, 0.0, 9.8], (4, 1))
W_B = np.tile([0.0, 5.6e-5, 4.7e-5], (4, 1))


@dataclass(frozen=True)
class SquareFault(OffsetFault):
    """A square wave of amplitude ``size``: on for ``half_period_s``, off as long, ..."""

    name: ClassVar[str] = "square"
    summary: ClassVar[str] = "a square wave of amplitude size"
    toml: ClassVar[tuple[TomlKey, ...]] = (
        TomlKey("amplitude_ug", "size", "ug", -1e6, 1e6, (FaultKind.ACCEL,)),
        TomlKey("amplitude_dph", "size", DPH, -3.6e4, 3.6e4, (FaultKind.GYRO,)),
        TomlKey("half_period_s", "half_period_s", 1.0, 0.0, 1e4, lo_open=True))
    study_size: ClassVar[StudySize | None] = "sigma"

    half_period_s: float | None = field(default=None, metadata=param(
        "the half period, a finite number > 0 s", lambda v: v > 0.0))

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        k = np.asarray(k)
        k0, _ = self.sample_range(dt)
        half = max(1, int(round(self.half_period_s / dt)))
        return np.where(self.active(k, dt) & ((k - k0) // half % 2 == 0), self.size, 0.0)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        return cls(case.kind, case.sensor, cls.name, case.start_s, case.size_si,
                   half_period_s=0.5)


@pytest.fixture
def square():
    register_fault(SquareFault)
    yield SquareFault
    unregister_fault("square")


def test_registered_type_is_built_by_sensor_fault_and_round_trips(square):
    assert "square" in FAULT_TYPES and fault_class("square") is square
    flt = SensorFault("gyro", 1, "square", 2.0, 1e-5, half_period_s=0.25)
    assert isinstance(flt, square)
    assert SensorFault.from_dict(flt.to_dict()) == flt
    with pytest.raises(ConfigurationError, match="half_period_s is required"):
        SensorFault("gyro", 1, "square", 2.0, 1e-5)
    with pytest.raises(ConfigurationError, match="only a square fault takes half_period_s"):
        SensorFault("gyro", 1, "step", 2.0, 1e-5, half_period_s=0.25)


def test_unregistered_after_the_fixture():
    assert "square" not in FAULT_TYPES
    with pytest.raises(ConfigurationError, match="type = 'square'"):
        SensorFault("gyro", 1, "square", 2.0, 1e-5, half_period_s=0.25)


def test_the_error_model_and_apply_add_the_wave(square):
    flt = SensorFault("accel", 2, "square", 0.5, 2e-3, 2.0, half_period_s=0.1)
    base = SensorErrors.paper()
    clean = SensorErrorModel(base, H, RATE, 4).apply(F_B, W_B, n_samples=300)
    hit = SensorErrorModel(base.with_(faults=(flt,)), H, RATE, 4)
    out = [hit.apply(F_B, W_B, n_samples=m) for m in (120, 180)]
    accel = np.concatenate([o.accel for o in out])
    k = np.arange(300)
    want = np.where((k >= 50) & (k < 250) & ((k - 50) // 10 % 2 == 0), 2e-3, 0.0)
    np.testing.assert_allclose(accel[:, 2] - clean.accel[:, 2], want, rtol=0, atol=1e-15)
    assert np.array_equal(np.delete(accel, 2, 1), np.delete(clean.accel, 2, 1))
    bias = np.concatenate([o.accel_bias_true for o in out])
    np.testing.assert_array_equal(bias[:, 2], base.accel_bias[2] + want)   # an offset
    applied = flt.apply(clean.accel, DT)
    np.testing.assert_allclose(applied[:, 2] - clean.accel[:, 2], want, rtol=0, atol=1e-15)


def test_scenario_toml_takes_the_type_and_its_keys(square, tmp_path):
    d = load_scenario(EXAMPLE).to_dict()
    d["errors"]["faults"] = [{"kind": "gyro", "sensor": 2, "type": "square", "start_s": 3.0,
                              "amplitude_dph": 0.2, "half_period_s": 1.5}]
    sc = scenario_from_dict(d)
    (flt,) = sc.errors.faults
    assert isinstance(flt, square) and flt.sensor == 1 and flt.half_period_s == 1.5
    assert flt.size == pytest.approx(0.2 * DPH, rel=1e-12)
    back = load_scenario(sc.save_toml(tmp_path / "s.toml"))
    assert back.to_dict() == sc.to_dict()
    assert "amplitude_dph" in (tmp_path / "s.toml").read_text()

    def bad(fault, key, match):
        dd = dict(d)
        dd["errors"] = {**d["errors"], "faults": [fault]}
        with pytest.raises(ScenarioError, match=match) as exc:
            scenario_from_dict(dd)
        assert exc.value.field == f"errors.faults[0].{key}"

    ok = d["errors"]["faults"][0]
    bad({k: v for k, v in ok.items() if k != "half_period_s"}, "half_period_s", "required")
    bad({**ok, "amplitude_ug": 1.0}, "amplitude_ug", "use amplitude_dph")
    bad({**ok, "half_period_s": 0.0}, "half_period_s", "allowed range")
    bad({"kind": "gyro", "sensor": 1, "start_s": 1.0, "size_dph": 0.1, "half_period_s": 1.0},
        "half_period_s", "only a square sensor")


def _fdi_study_parser() -> argparse.ArgumentParser:
    from rrins_mj.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["fdi-study"]


def test_fdi_study_offers_and_runs_the_type(square):
    from rrins_mj.studies.fdi_study import STUDY_TYPES, fdi_study

    assert "square" in STUDY_TYPES
    p = _fdi_study_parser()
    types = next(a for a in p._actions if a.dest == "types")
    assert "square" in types.default.split(",")
    assert "square: a square wave of amplitude size" in types.help
    assert "square" in p.description
    res = fdi_study(runs=2, seed=1, layouts=("dodecahedron",), types=("square",),
                    sizes_sigma=(20.0,), windows_s=(1.0,), fault_s=4.0, fa_span_s=10.0)
    (row,) = res["rows"]
    assert row["type"] == "square" and row["size_unit"] == "window sigma"
    assert row["p_detect"] == 1.0


# ------------------------------------------- plug-ins: base-motion terms and modulation schedules
# Plug-ins of the motion layer: a base-motion term type and a modulation schedule.
#
# Each toy is registered by a fixture that unregisters it afterwards, and is shown to reach
# what reads the registry: a scenario's ``[base_motion]`` tables, the kinematic simulator and
# the MuJoCo drive (terms); ``get_schedule``, ``navigate --modulation`` and the kinematic
# modulation increments (schedules).
# ------------------------------------------------------------------------------ base motion
@dataclass(frozen=True)
class Wobble:
    """A toy angular term: ``amplitude sin(2 pi t / period)`` about one axis (deg, s)."""

    axis: str
    amplitude_deg: float
    period_s: float

    kind = "angular"

    def values(self, t):
        w = 2.0 * math.pi / self.period_s
        A = math.radians(self.amplitude_deg)
        s, c = np.sin(w * np.asarray(t, float)), np.cos(w * np.asarray(t, float))
        return A * s, A * w * c, -A * w * w * s


@pytest.fixture
def wobble():
    bm.register_term("wobble")(Wobble)
    yield Wobble
    bm.unregister_term("wobble")


TOML = """
name = "wobbly"
imu_rate_hz = 100.0

[base_motion]
centre_m = [0.0, 0.0, -1.0]

[[base_motion.wobble]]
axis = "x"
amplitude_deg = 1.5
period_s = 4.0

[[stops]]
roll_deg = 0.0
pitch_deg = 0.0
heading_deg = 0.0
dwell_s = 1.0
"""


def test_a_registered_term_is_read_from_a_scenario_and_simulated(wobble, tmp_path):
    path = tmp_path / "wobbly.toml"
    path.write_text(TOML)
    sc = load_scenario(path)
    assert sc.moving_base and [type(t) for t in sc.base_motion.terms] == [wobble]
    assert sc.base_motion.to_dict()["wobble"] == [{"axis": "x", "amplitude_deg": 1.5,
                                                  "period_s": 4.0}]
    assert scenario_from_dict(sc.to_dict()).base_motion == sc.base_motion
    assert load_scenario(sc.save_toml(tmp_path / "back.toml")).base_motion == sc.base_motion
    # the same law as a sway: the kinematic simulator gives the same log
    sway = bm.MovingBase([bm.Sway("x", 1.5, 4.0)], centre_m=(0.0, 0.0, -1.0))
    kw = dict(duration_s=2.0, earth=EARTH, errors=SensorErrors.ideal(4), rng=3)
    a = kinematic_log(sc.base_motion, **kw)
    b = kinematic_log(sway, **kw)
    assert a.meta["base_motion"]["wobble"] and not np.allclose(a.gyro, a.gyro[0])
    np.testing.assert_array_equal(a.dtheta, b.dtheta)
    np.testing.assert_array_equal(a.dvel, b.dvel)
    # the errors name it among the allowed tables
    with pytest.raises(ScenarioError, match="wobble"):
        scenario_from_dict({**sc.to_dict(), "base_motion": {"wobbel": []}})


def test_a_registered_term_drives_the_mujoco_base(wobble):
    from rrins_mj.sim.physics.platform import Platform

    toy = bm.MovingBase([wobble("y", 1.0, 3.0)])
    same = bm.MovingBase([bm.Sway("y", 1.0, 3.0)])
    segs = []
    for motion in (toy, same):
        p = Platform(base_motion=motion)
        segs.append(p.dwell(0.2))
        p.close()
    assert np.abs(segs[0].omega_b).max() > 1e-3          # the base moved
    np.testing.assert_array_equal(segs[0].f_b, segs[1].f_b)
    np.testing.assert_array_equal(segs[0].omega_b, segs[1].omega_b)


def test_term_registry_rejects_a_taken_name_and_unknown_terms(wobble):
    with pytest.raises(ConfigurationError, match="already registered|must be a word"):
        bm.register_term("sway")(wobble)
    with pytest.raises(ConfigurationError, match="Wobble"):
        bm.MovingBase([object()])
    bm.unregister_term("wobble")
    with pytest.raises(ConfigurationError, match="unknown key"):
        bm.MovingBase.from_dict({"wobble": [{"axis": "x", "amplitude_deg": 1.0,
                                             "period_s": 2.0}]})


# ------------------------------------------------------------------------------ schedules
@pytest.fixture
def half_turns():
    @mod.register_schedule("half-turns", cancels="horizontal biases, toy: outer +-180 deg")
    def build(*, rotate_s, stop_s, **_):
        return (mod.Step(0, 180.0, rotate_s, stop_s), mod.Step(0, -180.0, rotate_s, stop_s)), \
            False

    yield "half-turns"
    mod.unregister_schedule("half-turns")


def test_a_registered_schedule_is_offered_by_navigate(half_turns, capsys, tmp_path):
    from rrins_mj.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["navigate", "examples/paper-group-1.toml", "--duration-s", "60",
                              "--json", str(tmp_path / "n.json"), "--modulation", half_turns])
    assert args.modulation == half_turns
    with pytest.raises(SystemExit):
        parser.parse_args(["navigate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.count("half-turns (horizontal biases, toy: outer +-180 deg)") == 2  # both lists
    assert "dual-axis-8 (" in text


def test_a_registered_schedule_runs_through_the_increments_and_navigation(half_turns):
    sched = mod.get_schedule(half_turns, rotate_s=3.0, stop_s=27.0)
    assert sched.period_s == 60.0 and half_turns in mod.schedule_names()
    C = mod.mean_dcm_bn(sched)
    # a horizontal bias along its own axis averages away (the transits leave a cross term)
    np.testing.assert_allclose(np.diag(C), [0.0, 0.0, 1.0], atol=1e-3)
    lay = tetrahedron()
    errors = SensorErrors.ideal(lay.n)
    t, dth, dv, q = modulation_increments(sched, earth=EARTH, duration_s=120.0, rate_hz=50.0,
                                          axes=lay.H, errors=errors, rng=1)
    assert np.ptp(q[:, 0]) == pytest.approx(math.pi, abs=1e-9)
    bi = fuse_increments(t, dth, dv, axes=lay)
    sol = navigate(t, bi.dtheta_b, bi.dvel_b, earth=EARTH, dcm_bn0=mod.joint_dcm(q[0] * 0))
    err = sol.position_error_n(EARTH.latitude, 0, 0)
    assert np.abs(err).max() < 0.5                           # ideal sensors: no drift to speak of
    with pytest.raises(ConfigurationError, match="half-turns"):
        mod.get_schedule("nope")


# ------------------------------------------------------------------------ the 0.2 module paths
def test_the_old_module_paths_import_the_moved_modules_with_a_warning():
    # every 0.2 path is the moved module itself (classes and registries shared), and its
    # first use warns with the new path; `rrins_mj.frames`-style attributes too
    code = """
import importlib, warnings
import rrins_mj as rm
from rrins_mj._compat import MOVED
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    frames = rm.frames
assert frames is importlib.import_module("rrins_mj.core.frames") and caught
bad = []
for old, new in MOVED.items():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    ok = mod is importlib.import_module(new) and any(
        issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)
    if not ok:
        bad.append(old)
from rrins_mj.sensor_errors import SensorErrors
assert SensorErrors is rm.SensorErrors
print(",".join(bad) or "ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "ok", out.stdout + out.stderr


# ---------------------------------------------------------------------------- the registry
def test_one_registry_class_serves_every_plugin_kind():
    from rrins_mj.core.registry import Registry
    from rrins_mj.estimation.align.moving import ALIGN_METHODS
    from rrins_mj.studies.calibrations import CALIBRATIONS

    for reg in (registry.ESTIMATORS, ALIGN_METHODS, CALIBRATIONS, mod.SCHEDULES,
                bm.TERM_TYPES):
        assert isinstance(reg, Registry) and len(reg) >= 4
    r: Registry[int] = Registry("widget", int, reserved=("all",))
    assert r.add("a", 1) == 1 and r.add("a", 1) == 1       # the same item again: no change
    with pytest.raises(ConfigurationError, match="already registered; pass replace=True"):
        r.add("a", 2)
    assert r.add("a", 2, replace=True) == 2 and dict(r) == {"a": 2}
    for bad in ("all", "two words", "-x", 3):
        with pytest.raises(ConfigurationError, match="must be a word"):
            r.add(bad, 1)
    with pytest.raises(ConfigurationError, match="must be of type int"):
        r.add("b", "x")
    with pytest.raises(ConfigurationError, match="unknown widget 'c'; choose one of: a"):
        r.lookup("c")
    r.remove("a")
    r.remove("a")
    assert r.names() == () and "a" not in r
