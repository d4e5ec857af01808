"""The API pages (docs/api/*.md) document every public name of the package exactly once.

A public module is every module of ``rrins_mj`` whose dotted path has no part starting with
``_``, except the command line (``rrins_mj.cli``); its public names are its ``__all__``. The
pages are read as Sphinx reads them: each ``.. automodule::`` directive documents the names of
its ``:members:`` option (all of ``__all__`` when the option has no list, less
``:exclude-members:``); ``.. autosummary::`` entries only link to a name documented elsewhere.
A name re-exported by a package (``rrins_mj.Earth`` is ``rrins_mj.core.earth.Earth``) counts
as the same object, which must be documented once, with its module.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

import rrins_mj

API = Path(__file__).resolve().parents[1] / "docs" / "api"


def _public_modules() -> list[str]:
    names = ["rrins_mj"]
    for info in pkgutil.walk_packages(rrins_mj.__path__, "rrins_mj."):
        parts = info.name.split(".")
        if parts[1] != "cli" and not any(p.startswith("_") for p in parts):
            names.append(info.name)
    return names


@dataclass
class _Page:
    automodules: dict[str, dict[str, str]] = field(default_factory=dict)
    #: autosummary entries, resolved against the module of the last automodule before them
    summary: list[str] = field(default_factory=list)


_DIRECTIVE = re.compile(r"^\.\. (automodule|autosummary|currentmodule)::\s*(\S*)")
_OPTION = re.compile(r"^\s+:([a-z-]+):\s*(.*)$")


def _parse(text: str) -> _Page:
    page, current, kind = _Page(), "", ""
    for line in text.splitlines():
        m = _DIRECTIVE.match(line)
        if m:
            kind, arg = m.groups()
            if kind == "automodule":
                page.automodules[arg] = {}
                current = arg
            elif kind == "currentmodule":
                current = "" if arg == "None" else arg
            continue
        if line.startswith("```") or not line.strip():
            kind = "" if line.startswith("```") else kind
            continue
        opt = _OPTION.match(line)
        if opt and kind == "automodule":
            page.automodules[current][opt.group(1)] = opt.group(2).strip()
        elif kind == "autosummary" and not opt and line.startswith(" "):
            name = line.strip().lstrip("~")
            page.summary.append(f"{current}.{name}" if current else name)
    return page


PAGES = {p.name: _parse(p.read_text(encoding="utf-8")) for p in sorted(API.glob("*.md"))}
MODULES = _public_modules()


def _module(name: str) -> ModuleType:
    return importlib.import_module(name)


def _resolve(dotted: str) -> Any:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def _names(options: dict[str, str], module: str) -> list[str]:
    if "members" not in options:
        return []
    listed = options["members"]
    names = ([n.strip() for n in listed.split(",")] if listed
             else list(_module(module).__all__))
    excluded = {n.strip() for n in options.get("exclude-members", "").split(",")}
    return [n for n in names if n and n not in excluded]


def _documented() -> list[tuple[str, str, Any]]:
    """(module, name, object) of every name an automodule directive documents."""
    return [(mod, name, getattr(_module(mod), name))
            for page in PAGES.values() for mod, options in page.automodules.items()
            for name in _names(options, mod)]


def _same(name: str, obj: Any, other_name: str, other: Any) -> bool:
    if inspect.isclass(obj) or inspect.isroutine(obj):
        return obj is other
    return obj is other and name == other_name


def test_every_public_module_states_its_public_names():
    missing = [m for m in MODULES if "__all__" not in vars(_module(m))]
    assert not missing, f"modules without __all__: {missing}"


def test_every_public_module_has_an_automodule_directive():
    documented = [m for page in PAGES.values() for m in page.automodules]
    assert sorted(set(documented)) == sorted(documented), "a module documented twice"
    assert set(documented) - set(MODULES) == set(), "a directive names no public module"
    undocumented = sorted(set(MODULES) - set(documented))
    assert not undocumented, f"public modules on no page of docs/api/: {undocumented}"


@pytest.mark.parametrize("module", MODULES)
def test_every_public_name_is_documented_once(module):
    documented = _documented()
    for name in _module(module).__all__:
        obj = getattr(_module(module), name)
        where = [f"{m}.{n}" for m, n, o in documented if _same(name, obj, n, o)]
        assert len(where) == 1, f"{module}.{name} is documented at {where or 'no place'}"


def test_every_documented_name_has_text_on_its_page():
    """autodoc leaves out a name without a docstring (a constant without a ``#:`` comment)."""
    pycode = pytest.importorskip("sphinx.pycode")
    attr_docs: dict[str, set[str]] = {}
    bare = []
    for module, name, obj in _documented():
        if inspect.isclass(obj) or inspect.isroutine(obj):
            if not (obj.__doc__ or "").strip():
                bare.append(f"{module}.{name}")
            continue
        if module not in attr_docs:
            found = pycode.ModuleAnalyzer.for_module(module).find_attr_docs()
            attr_docs[module] = {key[1] for key in found if key[0] == ""}
        if name not in attr_docs[module]:
            bare.append(f"{module}.{name}")
    assert not bare, f"public names without a docstring or #: comment: {bare}"


def test_documented_names_are_public():
    for module, name, _ in _documented():
        assert name in _module(module).__all__, f"{module}.{name} is not in its __all__"


def test_index_lists_every_top_level_name():
    listed = [_resolve(entry) for entry in PAGES["index.md"].summary]
    for name in rrins_mj.__all__:
        obj = getattr(rrins_mj, name)
        assert any(o is obj for o in listed), f"rrins_mj.{name} is not listed on docs/api/index.md"


def test_summary_entries_link_to_documented_names():
    documented = _documented()
    for page, parsed in PAGES.items():
        for entry in parsed.summary:
            obj, name = _resolve(entry), entry.rsplit(".", 1)[1]
            assert any(_same(name, obj, n, o) for _, n, o in documented), (
                f"{page}: {entry} links to a name no page documents")


def test_parser_sees_a_missing_module(tmp_path):
    """The checks can fail: a page without one module's directive leaves that module out."""
    text = (API / "core.md").read_text(encoding="utf-8")
    assert "rrins_mj.core.units" in _parse(text).automodules
    cut = text.replace(".. automodule:: rrins_mj.core.units", ".. note::")
    assert "rrins_mj.core.units" not in _parse(cut).automodules
