"""The README is the front door: short, its images load wherever it is shown (PyPI, a
mirror, a wheel's metadata), its set-up commands are the ones CI runs, and its command table
lists every command."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from rrins_mj.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
MAX_LINES = 250

#: Markdown images ``![alt](target)`` and HTML ``<img src="target">``.
_IMAGE = re.compile(r"!\[[^\]]*\]\(\s*<?([^)\s>]+)|<img\b[^>]*\bsrc\s*=\s*[\"']?([^\"'\s>]+)",
                    re.IGNORECASE)


def _images(text: str) -> list[str]:
    return [a or b for a, b in _IMAGE.findall(text)]


def test_readme_is_at_most_250_lines():
    n = len(README.splitlines())
    assert n <= MAX_LINES, f"README.md has {n} lines; at most {MAX_LINES}: move detail to docs/"


def test_readme_images_are_absolute_urls():
    relative = [t for t in _images(README) if not t.startswith("https://")]
    assert not relative, f"relative image links in README.md: {relative}"


def test_the_image_pattern_finds_relative_links():
    text = '![a](docs/fdi_study.png)\n<img src="docs/x.png">\n![b](https://e.org/y.png)'
    assert _images(text) == ["docs/fdi_study.png", "docs/x.png", "https://e.org/y.png"]


def test_the_commands_ci_runs_are_in_the_readme():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "python3 -m pytest" in ci and "python3 -m sphinx -W --keep-going" in ci
    for command in ('python3 -m pip install . && rrins-mj reproduce',
                    'python3 -m pip install -e ".[test]" && python3 -m pytest',
                    'python3 -m pip install -e ".[docs]" && python3 -m sphinx -W --keep-going'
                    ' -b html docs docs/_build/html'):
        assert f"\n{command}\n" in README, command


def test_the_command_table_lists_every_command():
    commands = next(a.choices for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    listed = re.findall(r"^\| `rrins-mj ([a-z-]+)", README, re.MULTILINE)
    assert sorted(listed) == sorted(commands)
