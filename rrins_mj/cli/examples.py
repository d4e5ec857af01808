"""``rrins-mj examples``: the example scenarios shipped with the package."""

from __future__ import annotations

import argparse
import re
import shutil
import textwrap
from pathlib import Path

from rrins_mj.cli.common import SubParsers
from rrins_mj.cli.formatting import HelpFormatter
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.io.resources import examples_dir


def register(sub: SubParsers) -> None:
    """Add the command to an argparse sub-parser set."""
    x = sub.add_parser("examples", formatter_class=HelpFormatter,
                       help="list the example scenarios shipped with the package, or copy them",
                       description="The example scenario files (TOML, every field commented) "
                                   "that come with the package: the paper's groups, a six-stop "
                                   "schedule, worse sensors, the systematic errors a "
                                   "calibration estimates, the dodecahedron, a sensor fault, "
                                   "a systematic calibration on the gimbal.")
    x.add_argument("--copy", metavar="DIR", default=None,
                   help="copy every example into DIR (created if needed)")
    x.add_argument("--force", action="store_true",
                   help="with --copy: overwrite files of the same name")
    x.set_defaults(func=run)


def _example_summary(path: Path) -> str:
    """The first sentence of an example's leading comment block."""
    text = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        body = line.lstrip("#").strip()
        if not body:
            break
        text.append(body)
    summary = " ".join(text)
    end = re.search(r"(?<!Tab)(?<!Fig)(?<!e\.g)(?<!i\.e)\.\s", summary)
    return summary if end is None else summary[:end.start() + 1]


def run(args: argparse.Namespace) -> int:
    src = examples_dir()
    files = sorted(src.glob("*.toml"))
    if not files:
        raise ConfigurationError(f"no example scenarios in {src}: reinstall rrins-mj")
    if args.copy is None:
        width = max(len(f.name) for f in files)
        print(f"example scenarios in {src}:")
        for f in files:
            lines = textwrap.wrap(_example_summary(f), 98 - width - 4) or [""]
            print(f"  {f.name:<{width}}  {lines[0]}")
            for extra in lines[1:]:
                print(f"  {'':<{width}}  {extra}")
        print("copy them with `rrins-mj examples --copy DIR`, then run one with\n"
              "`rrins-mj simulate DIR/paper-group-3.toml --out out`; the docs/method.md §N "
              "they cite\nships with the package: `rrins-mj docs method 4` prints §4")
        return 0
    dest = Path(args.copy)
    if dest.exists() and not dest.is_dir():
        raise ConfigurationError(f"--copy {dest}: exists and is not a directory")
    clash = [f.name for f in files if (dest / f.name).exists()]
    if clash and not args.force:
        raise ConfigurationError(f"--copy {dest}: {', '.join(clash)} already there; "
                                 "pass --force to overwrite them or choose another directory")
    try:
        dest.mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copyfile(f, dest / f.name)
    except OSError as exc:
        raise ConfigurationError(f"--copy {dest}: {exc.strerror or exc}") from None
    print(f"copied {len(files)} example scenarios to {dest}")
    return 0
