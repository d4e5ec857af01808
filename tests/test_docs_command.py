"""`rrins-mj docs`: where the shipped documents are, a section of the method, and every
``method.md §N`` that the package and the examples cite exists in the shipped method."""

from __future__ import annotations

import re
import tomllib
import webbrowser
from pathlib import Path

import pytest

from rrins_mj.cli import main
from rrins_mj.cli.docs import section_number, sections
from rrins_mj.io import resources

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

#: ``method.md §6.2``, also wrapped over a comment line or a string concatenation, and the
#: sections listed after it (``method.md §2, §6.6``, ``§6.2 and §6.3``).
_NUMBER = r"\d+(?:\.\d+)*"
CITATION = re.compile(rf"method\.md[\s#\"'`]*§\s*({_NUMBER})"
                      rf"((?:\s*(?:,|and|&)\s*§\s*{_NUMBER})*)")
#: The pointers to a section that the messages give: ``rrins-mj docs method 11.3``.
POINTER = re.compile(rf"rrins-mj[\s\"']*docs[\s\"']+method[\s\"']+§?({_NUMBER})")


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        status = main(["docs", *argv])
    except SystemExit as exc:
        status = int(exc.code or 0)
    out, err = capsys.readouterr()
    return status, out, err


def _method() -> dict[str, str]:
    return sections(resources.document("method").read_text(encoding="utf-8"))


def test_listing_gives_absolute_paths_that_exist(capsys):
    status, out, _ = _run(capsys)
    assert status == 0
    paths = {line.split(": ", 1)[0]: Path(line.split(": ", 1)[1])
             for line in out.splitlines() if not line.startswith(" ") and ": /" in line}
    assert set(paths) == {"method", "architecture", "changelog"}
    for path in paths.values():
        assert path.is_absolute() and path.is_file(), path
    assert paths["method"].name == "method.md"


def test_changelog_ships_with_the_package():
    assert "CHANGELOG.md" in PYPROJECT["tool"]["setuptools"]["package-data"]["rrins_mj.docs"]
    assert resources.document("changelog").read_text(encoding="utf-8") == \
        (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")


def test_project_urls():
    urls = PYPROJECT["project"]["urls"]
    assert {"Documentation", "Changelog", "Source"} <= set(urls)
    assert all(u.startswith("https://") for u in urls.values())


@pytest.mark.parametrize("spelling", ["11.3", "§11.3", "§ 11.3", "11.3."])
def test_prints_one_section(capsys, spelling):
    status, out, _ = _run(capsys, "method", spelling)
    assert status == 0
    assert out.startswith("### 11.3 ")
    assert out == _method()["11.3"]
    assert "### 11.4" not in out and "### 11.2" not in out


def test_a_top_level_section_holds_its_subsections(capsys):
    status, out, _ = _run(capsys, "method", "6")
    assert status == 0 and out.startswith("## 6. ")
    heads = re.findall(r"^#+ (\S+)", out, re.MULTILINE)
    assert heads[0] == "6." and heads[1:] == ["6.1", "6.2", "6.3", "6.4", "6.5", "6.6"]


def test_section_ends_at_a_heading_of_the_same_or_higher_level():
    text = ("# Title\n\n## 1. One\na\n### 1.1 Sub\nb\n#### Note\nc\n### 1.2 Next\nd\n"
            "## Unnumbered\ne\n## 2. Two\nf\n")
    found = sections(text)
    assert list(found) == ["1", "1.1", "1.2", "2"]
    assert found["1.1"] == "### 1.1 Sub\nb\n#### Note\nc\n"
    assert found["1.2"] == "### 1.2 Next\nd\n"
    assert found["1"].endswith("### 1.2 Next\nd\n")
    assert found["2"] == "## 2. Two\nf\n"
    assert section_number(" §11.3. ") == "11.3"


@pytest.mark.parametrize("section", ["12", "11.99", "abc"])
def test_unknown_section_is_a_user_error(capsys, section):
    status, out, err = _run(capsys, "method", section)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    tops = [k for k in _method() if "." not in k]
    assert err.startswith("rrins-mj: error: ") and re.findall(r"§(\d+)", err) == tops


def test_open_without_a_viewer_says_so_in_one_line(capsys, monkeypatch):
    opened: list[str] = []
    monkeypatch.setattr(webbrowser, "open", lambda url: opened.append(url) or False)
    status, out, err = _run(capsys, "--open")
    assert status == 1 and out == ""
    assert len(err.strip().splitlines()) == 1 and str(resources.document("method")) in err
    assert opened == [resources.document("method").as_uri()]
    monkeypatch.setattr(webbrowser, "open", lambda url: True)
    status, out, _ = _run(capsys, "--open")
    assert status == 0 and "method.md" in out


def _citations() -> dict[str, str]:
    """Every ``method.md §N`` cited in rrins_mj/ and examples/, section -> first file."""
    files = [p for p in (ROOT / "rrins_mj").rglob("*") if p.suffix in (".py", ".toml", ".md")]
    files += [p for p in (ROOT / "examples").glob("*") if p.is_file()]
    cited: dict[str, str] = {}
    for path in files:
        if "__pycache__" in path.parts:
            continue
        for m in CITATION.finditer(path.read_text(encoding="utf-8")):
            for number in [m.group(1), *re.findall(_NUMBER, m.group(2))]:
                cited.setdefault(number, str(path.relative_to(ROOT)))
        for m in POINTER.finditer(path.read_text(encoding="utf-8")):
            cited.setdefault(m.group(1), str(path.relative_to(ROOT)))
    return cited


def test_every_cited_section_exists_in_the_shipped_method():
    cited = _citations()
    assert len(cited) >= 20 and {"4", "6.2", "11.3"} <= set(cited)   # the grep finds them
    missing = {n: where for n, where in cited.items() if n not in _method()}
    assert not missing, f"cited but not in docs/method.md: {missing}"


def test_citation_pattern():
    text = ('x (docs/method.md §2, §6.6) y "docs/method.md "\n    "§11" z\n# docs/method.md\n'
            '# §1) and docs/method.md §6.2 and §6.3.')
    found = [[m.group(1), *re.findall(_NUMBER, m.group(2))] for m in CITATION.finditer(text)]
    assert found == [["2", "6.6"], ["11"], ["1"], ["6.2", "6.3"]]


def test_report_md_says_where_the_cited_method_is(tmp_path, capsys):
    """A reader of report.md (on a machine with a wheel, no docs/ folder) is told how to reach
    the docs/method.md §N it cites, at its top and at its end."""
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--quiet", "--no-figures", "--dwell-s", "5",
                 "--mc-draws", "0"]) == 0
    capsys.readouterr()
    lines = (out / "report.md").read_text(encoding="utf-8").rstrip().splitlines()
    assert any("docs/method.md §" in line for line in lines)
    for part in (lines[:8], lines[-3:]):
        pointer = [line for line in part if "`rrins-mj docs method " in line]
        assert pointer and "`rrins-mj docs`" in pointer[0], part


def test_scenario_reference_prints_every_key_of_a_table(capsys):
    """`docs scenario TABLE` prints the loader's own rows; an unknown table is a user error."""
    from rrins_mj.io.scenario_fields import all_fields

    assert main(["docs", "scenario", "earth"]) == 0
    out = capsys.readouterr().out
    keys = [f.key for f in all_fields() if f.table == "[earth]"]
    assert keys and all(f"  {k} (" in out for k in keys)
    assert "[[stops]]" not in out
    assert main(["docs", "scenario"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {f.key} (" in out for f in all_fields())
    status, out, err = _run(capsys, "scenario", "nope")
    assert status == 2 and out == "" and "no table 'nope'" in err
    assert len(err.strip().splitlines()) == 1
