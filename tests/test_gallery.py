"""The example gallery (docs/gallery/): every script compiles, imports only what exists, and
has the title sphinx-gallery makes its page from. The docs build runs them (docs/conf.py)."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

import rrins_mj

GALLERY = Path(__file__).resolve().parents[1] / "docs" / "gallery"
SCRIPTS = sorted(GALLERY.glob("*.py"))


def _title(tree: ast.Module) -> str | None:
    """The reST title of a module docstring: a line underlined by '=' of at least its length."""
    doc = ast.get_docstring(tree, clean=True)
    if not doc:
        return None
    lines = doc.splitlines()
    for above, below in zip(lines, lines[1:], strict=False):
        if above.strip() and set(below.strip()) == {"="} and len(below.strip()) >= len(above):
            return above.strip()
    return None


def test_the_gallery_has_eight_titled_examples_and_a_header():
    assert (GALLERY / "GALLERY_HEADER.rst").is_file()
    titled = [p.name for p in SCRIPTS if _title(ast.parse(p.read_text(encoding="utf-8")))]
    assert len(titled) >= 8, f"examples with a docstring title: {titled}"
    assert len(titled) == len(SCRIPTS), "every example needs a docstring title"


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_compiles_and_its_imports_resolve(path):
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, filename=str(path))
    compile(tree, str(path), "exec")
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                importlib.import_module(alias.name)
        elif isinstance(node, ast.ImportFrom) and node.module:
            module = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(module, alias.name) or importlib.util.find_spec(
                    f"{node.module}.{alias.name}") is not None, f"{node.module}.{alias.name}"


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_uses_the_public_api(path):
    """No private module or name of the package, and every ``rm.X`` in ``rrins_mj.__all__``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    aliases = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.Import)
               for a in n.names if a.name == "rrins_mj"}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rrins_mj"):
            parts = [*node.module.split("."), *(a.name for a in node.names)]
            assert not any(p.startswith("_") for p in parts), f"{path.name}: {node.module}"
        elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id in aliases):
            assert node.attr in rrins_mj.__all__, f"{path.name}: rrins_mj.{node.attr}"
