"""Every command's --help: fits 100 columns, every option explained, each default shown once;
every script's --help answers at once without running anything."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rrins_mj.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p for p in (ROOT / "scripts").glob("*.py") if p.name != "benchutil.py")


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


COMMANDS = sorted(_subparsers(build_parser()))


def test_every_command_is_listed():
    assert {"reproduce", "simulate", "estimate", "detect", "render", "montecarlo", "regress",
            "optimize", "examples"} <= set(COMMANDS)


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_fits_and_explains_every_option(command, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")          # a wide terminal still gets 100 columns
    parser = build_parser() if command is None else _subparsers(build_parser())[command]
    text = parser.format_help()
    widths = [len(line) for line in text.splitlines()]
    assert max(widths) <= 100, (command, max(widths))
    assert "(default: None)" not in text
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction,
                               argparse._VersionAction)):
            continue
        assert action.help, f"{command}: {action.option_strings or action.dest} has no help"
    for line in re.split(r"\n\s*-", text):
        assert line.count("(default") <= 1, (command, line)


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_script_help_runs_nothing(script, tmp_path):
    r = subprocess.run([sys.executable, str(script), "--help"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("usage:"), r.stdout[:300]
    assert list(tmp_path.iterdir()) == []          # no benchmark.json, no results
