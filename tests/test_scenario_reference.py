"""The scenario field table (rrins_mj.io.scenario_fields) against the loader that reads it.

The documentation's scenario reference is rendered from that table at build time
(docs/_ext/scenario_reference.py); these tests check that it lists every key the loader
accepts, that the loader refuses a key the table does not list, and that the ranges it
states are the ones the loader enforces.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import re
import tomllib
from pathlib import Path

import pytest

from rrins_mj.core.exceptions import ScenarioError
from rrins_mj.io import scenario_fields
from rrins_mj.io.scenario import scenario_from_dict
from rrins_mj.io.scenario_errors import ERROR_KEYS
from rrins_mj.io.scenario_fields import FIELDS, all_fields, allowed_keys, table_order
from rrins_mj.motion.base_motion import TERM_TYPES
from rrins_mj.sensors.faults import FAULT_TYPES, fault_class
from rrins_mj.sensors.gimbal_config import GimbalConfig

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
_STOP = {"roll_deg": 0.0, "pitch_deg": 0.0, "heading_deg": 0.0, "dwell_s": 10.0}
_FAULT = {"kind": "gyro", "sensor": 1, "type": "step", "start_s": 1.0, "size_dph": 0.1}
#: A valid table for each table path, which a test adds one key to.
_BASE_TABLES: dict[str, dict] = {
    "earth": {"model": "custom"},
    "platform": {},
    "errors": {"preset": "paper"},
    "gimbal": {},
    "base_motion": {},
    "base_motion.sway": {"axis": "x", "amplitude_deg": 0.1, "period_s": 8.0},
    "base_motion.linear": {"axis": "z", "amplitude_m": 0.1, "period_s": 8.0},
    "base_motion.vibration": {"axis": "z", "rms": 0.01, "band_hz": [5.0, 40.0]},
    "base_motion.shock": {"axis": "z", "peak": 1.0, "duration_s": 0.02, "time_s": 1.0},
}
_WGS84_ONLY = {"height_m"}


def _scenario_with(path: str, key: str, value: object) -> dict:
    """A valid scenario dictionary with ``key = value`` in the table at ``path``."""
    d: dict = {"stops": [dict(_STOP)]}
    if path == "":
        d[key] = value
    elif path == "stops":
        d["stops"][0][key] = value
    elif path == "errors.faults":
        d["errors"] = {"faults": [{**_FAULT, key: value}]}
    elif path.startswith("base_motion."):
        term = path.split(".")[1]
        d["base_motion"] = {term: [{**_BASE_TABLES[path], key: value}]}
    else:
        table = copy.deepcopy(_BASE_TABLES[path])
        if path == "earth" and key in _WGS84_ONLY:
            table["model"] = "wgs84"
        table[key] = value
        d[path] = table
    return d


def _allowed_in_message(message: str) -> set[str]:
    """The allowed keys a loader message lists (``allowed: a, b`` or ``allowed: ['a', 'b']``)."""
    tail = message.split("allowed: ", 1)[1]
    if tail.startswith("["):
        return set(ast.literal_eval(tail[:tail.index("]") + 1]))
    return {m.group(0) for k in tail.split(",") if (m := re.match(r"\w+", k.strip()))}


@pytest.mark.parametrize("path", ["", "stops", "earth", "platform", "errors", "errors.faults",
                                  "gimbal", "base_motion.sway", "base_motion.linear",
                                  "base_motion.vibration", "base_motion.shock"])
def test_reference_lists_every_key_the_loader_accepts(path):
    with pytest.raises(ScenarioError, match="unknown") as exc:
        scenario_from_dict(_scenario_with(path, "no_such_key", 1.0))
    accepted = _allowed_in_message(str(exc.value))
    header = {"": "", "stops": "[[stops]]", "errors.faults": "[[errors.faults]]"}.get(
        path, f"[[{path}]]" if path.startswith("base_motion.") else f"[{path}]")
    documented = {f.key for f in all_fields() if f.table == header}
    documented |= allowed_keys(path) - {f.key for f in FIELDS if f.path == path}  # sub-tables
    assert accepted == documented


def test_the_table_covers_the_classes_the_loader_builds():
    assert allowed_keys("gimbal") == {f.name for f in dataclasses.fields(GimbalConfig)}
    for name, cls in TERM_TYPES.items():
        keys = {f.name for f in dataclasses.fields(cls) if f.name != "draw"}
        assert allowed_keys(f"base_motion.{name}") == keys, name
    assert allowed_keys("base_motion") == {"centre_m", *TERM_TYPES}
    assert set(ERROR_KEYS) | {"preset", "g_unit_mps2", "faults"} == allowed_keys("errors")
    fault_keys = {f.key for f in scenario_fields.fault_type_fields()}
    assert fault_keys == {k.key for t in FAULT_TYPES for k in fault_class(t).toml}
    assert {"[[stops]]", "[earth]", "[errors]", "[[errors.faults]]", "[platform]",
            "[gimbal]", "[base_motion]"} <= set(table_order())


def _key_paths(d: dict, path: str = ""):
    """(table path, key) of every key of a scenario dictionary (arrays of tables entered)."""
    for key, value in d.items():
        sub = f"{path}.{key}" if path else key
        if isinstance(value, dict):
            yield from _key_paths(value, sub)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for v in value:
                yield from _key_paths(v, sub)
        else:
            yield path, key


@pytest.mark.parametrize("example", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_every_key_of_the_examples_and_their_records_is_documented(example):
    d = tomllib.loads(example.read_text(encoding="utf-8"))
    rows = {(f.path, f.key) for f in all_fields()}
    record = scenario_from_dict(d).to_dict()
    for where, key in [*_key_paths(d), *_key_paths(record)]:
        assert (where, key) in rows, f"{where}.{key}"


_REMOVED = [("", "seed", 3), ("earth", "latitude_deg", 45.0), ("platform", "max_slew_s", 30.0),
            ("stops", "label", "first"), ("errors", "gyro_bias_dph", 0.01),
            ("errors", "g_unit_mps2", 9.8), ("errors.faults", "duration_s", 5.0),
            ("gimbal", "encoder_noise_arcsec", 1.0), ("base_motion.sway", "phase_deg", 10.0),
            ("base_motion.shock", "recovery_s", 0.5)]


@pytest.mark.parametrize("path, key, value", _REMOVED)
def test_a_key_removed_from_the_table_is_refused(monkeypatch, path, key, value):
    d = _scenario_with(path, key, value)
    scenario_from_dict(copy.deepcopy(d))               # accepted while the table lists it
    monkeypatch.setattr(scenario_fields, "FIELDS",
                        tuple(f for f in FIELDS if (f.path, f.key) != (path, key)))
    with pytest.raises(ScenarioError, match=rf"{re.escape(key)}.*(unknown|allowed)"):
        scenario_from_dict(d)


def _ranged_rows():
    return [f for f in FIELDS if f.lo is not None and f.hi is not None]


@pytest.mark.parametrize("row", _ranged_rows(), ids=lambda f: f"{f.path}.{f.key}")
def test_the_stated_range_is_the_one_enforced(row):
    beyond = row.hi + max(1.0, abs(row.hi))
    value: object = beyond
    if row.type.startswith(("2 ", "3 ")):
        value = [beyond] * int(row.type[0])
    elif row.type.startswith("(n, 3)") and row.path == "gimbal":
        value = [[beyond] * 3] * 4
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(_scenario_with(row.path, row.key, value))
    message = str(exc.value)
    assert row.key in message
    if row.key != "centre_m":            # "|x| <= 1000" says the same range in other words
        assert f"{row.lo:g}, {row.hi:g}" in message, message
