#!/usr/bin/env python3
"""The package's import graph, read from the source (no module is imported): cycles, where
argparse is used, imports written inside functions, and the layer each module belongs to.

    python3 scripts/import_graph.py            # the report
    python3 scripts/import_graph.py --edges    # also every edge

tests/test_architecture.py checks the same graph against the rules of docs/architecture.md.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "rrins_mj"

#: External packages an import inside a function may guard: heavy to import, optional, or not
#: on every platform.
HEAVY_EXTERNAL = {"mujoco", "matplotlib", "PIL", "scipy", "distributed", "dask",
                  "stable_baselines3", "torch", "gymnasium", "fcntl", "h5py", "pandas"}
#: Package modules that import MuJoCo (or gymnasium) when imported: others reach them lazily.
HEAVY_MODULES = {"rrins_mj.sim.physics.platform", "rrins_mj.sim.physics.rendering",
                 "rrins_mj.envs.stop_schedule", "rrins_mj.envs.calibration"}


@dataclass
class Graph:
    """Imports between the package's modules (``edges``) and of external packages."""

    modules: dict[str, Path]
    edges: dict[str, set[str]] = field(default_factory=dict)
    inner: dict[str, set[str]] = field(default_factory=dict)
    external: dict[str, set[str]] = field(default_factory=dict)
    inner_external: dict[str, set[str]] = field(default_factory=dict)

    def cycles(self) -> list[list[str]]:
        """Every elementary cycle found by a depth-first search (one per back edge)."""
        out, color, stack = [], {}, []

        def visit(u):
            color[u] = 1
            stack.append(u)
            for v in sorted(self.edges.get(u, ())):
                if color.get(v) == 1:
                    out.append(stack[stack.index(v):] + [v])
                elif v not in color:
                    visit(v)
            stack.pop()
            color[u] = 2

        for m in sorted(self.modules):
            if m not in color:
                visit(m)
        return out

    def reaches(self, start: str) -> set[str]:
        """Modules ``start`` imports, directly or through others."""
        seen, todo = set(), [start]
        while todo:
            for v in self.edges.get(todo.pop(), ()):
                if v not in seen:
                    seen.add(v)
                    todo.append(v)
        return seen


def _module_names(root: Path) -> dict[str, Path]:
    mods = {}
    for p in (root / PACKAGE).rglob("*.py"):
        parts = list(p.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _targets(mod: str, node, mods) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if not node.level:
        target = node.module
    else:
        base = mod.split(".") if mods[mod].name == "__init__.py" else mod.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    # from X import a, b: each name may be a module of the package
    return [f"{target}.{a.name}" if f"{target}.{a.name}" in mods else target
            for a in node.names]


def build(root: Path = ROOT) -> Graph:
    """Parse every module of the package under ``root``."""
    mods = _module_names(root)
    g = Graph(mods)
    for mod, path in mods.items():
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for t in _targets(mod, node, mods):
                if t is None:
                    continue
                inner = id(node) not in top
                if t in mods or t.split(".")[0] == PACKAGE:
                    while t not in mods and "." in t:
                        t = t.rsplit(".", 1)[0]
                    if t != mod:
                        g.edges.setdefault(mod, set()).add(t)
                        if inner:
                            g.inner.setdefault(mod, set()).add(t)
                else:
                    g.external.setdefault(mod, set()).add(t.split(".")[0])
                    if inner:
                        g.inner_external.setdefault(mod, set()).add(t.split(".")[0])
    return g


#: The layers from the bottom up (docs/architecture.md): a module imports only from its own
#: layer and the ones below it. ``sim.physics`` is the part of ``sim`` that imports MuJoCo.
LAYERS = ("core", "sensors", "motion", "io", "estimation", "sim", "envs", "studies", "cli")


def layer(mod: str) -> str:
    """The layer of a module (``LAYERS``), or ``facade`` for the package's ``__init__`` and
    ``__main__``."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "facade"


def rank(mod: str) -> int:
    """The layer's place in ``LAYERS`` (the facade is above them all)."""
    name = layer(mod)
    return LAYERS.index(name) if name in LAYERS else len(LAYERS)


def mujoco_importers(g: Graph) -> list[str]:
    """The modules that import MuJoCo themselves."""
    return sorted(m for m, ext in g.external.items() if "mujoco" in ext)


def upward_imports(g: Graph) -> list[tuple[str, str]]:
    """Imports from a module to one in a higher layer: the layering forbids them."""
    return sorted((m, t) for m, v in g.edges.items() for t in v if rank(t) > rank(m))


def report(g: Graph, edges: bool = False) -> str:
    lines = [f"{len(g.modules)} modules, "
             f"{sum(len(v) for v in g.edges.values())} imports between them"]
    cyc = g.cycles()
    lines.append(f"cycles: {len(cyc)}")
    lines += [f"  {' -> '.join(c)}" for c in cyc]
    root = sorted(m for m, v in g.edges.items() if PACKAGE in v)
    lines.append(f"modules importing the package's __init__: {', '.join(root) or '-'}")
    argp = sorted(m for m, ext in g.external.items() if "argparse" in ext)
    lines.append(f"argparse imported in: {', '.join(argp) or '-'}")
    lines.append(f"imports inside functions (package modules): "
                 f"{sum(len(v) for v in g.inner.values())}")
    lines += [f"  {m}: {', '.join(sorted(v))}" for m, v in sorted(g.inner.items())]
    lines.append("imports inside functions (external packages):")
    lines += [f"  {m}: {', '.join(sorted(v))}" for m, v in sorted(g.inner_external.items())]
    lines.append(f"modules importing MuJoCo: {', '.join(mujoco_importers(g)) or '-'}")
    up = upward_imports(g)
    lines.append(f"imports into a higher layer: {len(up)}")
    lines += [f"  {m} -> {t}" for m, t in up]
    by_layer: dict[str, list[str]] = {}
    for m in sorted(g.modules):
        by_layer.setdefault(layer(m), []).append(m)
    lines.append("layers:")
    lines += [f"  {k}: {len(v)} modules" for k, v in sorted(by_layer.items())]
    if edges:
        lines.append("edges:")
        lines += [f"  {m} -> {', '.join(sorted(v))}" for m, v in sorted(g.edges.items())]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--edges", action="store_true", help="also print every import edge")
    args = p.parse_args(argv)
    print(report(build(), edges=args.edges))
    return 0


if __name__ == "__main__":
    sys.exit(main())
