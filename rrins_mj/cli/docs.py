"""``rrins-mj docs``: the documents shipped with the package (the method the messages cite).

Messages, reports and the example scenarios cite the method as ``docs/method.md §N``; the
package carries that file, and ``rrins-mj docs method N`` prints section N of it, so a
citation resolves on an installed wheel as well as in a checkout.
"""

from __future__ import annotations

import argparse
import re
import sys
import webbrowser

from rrins_mj.cli.common import SubParsers, print_wrapped
from rrins_mj.cli.formatting import HelpFormatter
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.io.resources import DOCUMENTS, document
from rrins_mj.io.scenario_fields import all_fields, table_order

#: What ``rrins-mj docs scenario`` prints (not a file: the loader's own field table).
SCENARIO = "scenario"

#: A numbered Markdown heading: ``## 11. Title`` or ``### 11.3 Title``.
_HEADING = re.compile(r"^(#{1,6})\s+(\d+(?:\.\d+)*)\.?\s", re.MULTILINE)
#: Any Markdown heading (a section ends at the next one of the same or a higher level).
_ANY_HEADING = re.compile(r"^(#{1,6})\s", re.MULTILINE)


def sections(text: str) -> dict[str, str]:
    """The numbered sections of a Markdown document, number -> its text.

    Parameters
    ----------
    text : str
        The Markdown document.

    Returns
    -------
    dict of str to str
        ``"11"``, ``"11.3"``, ... -> the heading line and everything up to the next heading
        of the same or a higher level (fewer ``#``), in document order.
    """
    ends = [(m.start(), len(m.group(1))) for m in _ANY_HEADING.finditer(text)]
    out: dict[str, str] = {}
    for m in _HEADING.finditer(text):
        level = len(m.group(1))
        end = next((pos for pos, lev in ends if pos > m.start() and lev <= level), len(text))
        out[m.group(2)] = text[m.start():end].rstrip() + "\n"
    return out


def section_number(spelling: str) -> str:
    """``"§11.3"``, ``"11.3"``, ``"11.3."`` -> ``"11.3"`` (the key of :func:`sections`)."""
    return spelling.strip().lstrip("§").strip().rstrip(".")


def register(sub: SubParsers) -> None:
    """Add the command to an argparse sub-parser set."""
    d = sub.add_parser(
        "docs", formatter_class=HelpFormatter,
        help="the documents shipped with the package: where they are, a section of the method",
        description="Messages, reports and the example scenarios cite the method as "
                    "docs/method.md §N; the package carries it. Without a name, prints where "
                    "each shipped document is (absolute paths); with a name, prints that "
                    "document (Markdown); with a name and a section, only that section (its "
                    "heading and text up to the next heading of the same or a higher level).",
        epilog="Examples: `rrins-mj docs` (where the documents are); `rrins-mj docs method "
               "11.3` (or §11.3: the section a message cites); `rrins-mj docs --open` (the "
               "method in the default viewer). An unknown section exits 2 and lists the "
               "document's top-level sections.")
    d.add_argument("name", nargs="?", choices=(*DOCUMENTS, SCENARIO), default=None,
                   help="the document to print: " + "; ".join(
                       f"{k}: {v}" for k, v in DOCUMENTS.items())
                   + f"; {SCENARIO}: every key of a scenario file, table by table (type, "
                     "unit, default, allowed values, meaning), from the loader's own table")
    d.add_argument("section", nargs="?", default=None,
                   help="a section number as cited, e.g. 11.3 or §11.3 (needs NAME); for "
                        "scenario, one table: earth, stops, errors.faults, gimbal, ...")
    d.add_argument("--path", action="store_true", help="print only the document's file path")
    d.add_argument("--open", action="store_true",
                   help="open the document (default: the method) with the platform's default "
                        "viewer; where there is none (a headless machine) says so in one line "
                        "and exits 1")
    d.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.open and args.name == SCENARIO:
        raise ConfigurationError("--open opens a document file: method, architecture or "
                                 "changelog; print the scenario keys with `rrins-mj docs "
                                 "scenario`")
    if args.open:
        return _open(args.name or "method")
    if args.name == SCENARIO:
        return _scenario(args.section)
    if args.name is None:
        for name, what in DOCUMENTS.items():
            print(f"{name}: {document(name)}")
            print_wrapped(what, "  ")
        print_wrapped("print one with `rrins-mj docs NAME`, a section with `rrins-mj docs "
                      "method 11.3`; the scenario files' keys with `rrins-mj docs scenario`")
        return 0
    path = document(args.name)
    if args.path:
        print(path)
        return 0
    text = path.read_text(encoding="utf-8")
    if args.section is None:
        print(text, end="")
        return 0
    found = sections(text)
    key = section_number(args.section)
    if key not in found:
        top = ", ".join(f"§{k}" for k in found if "." not in k) or "none"
        raise ConfigurationError(f"{args.name}.md has no section {args.section!r}; its "
                                 f"top-level sections are {top} (subsections as 11.3)")
    print(found[key], end="")
    return 0


def _scenario(table: str | None) -> int:
    """Print the scenario keys, every table or one (``"earth"``, ``"[earth]"``, ``"stops"``)."""
    fields = all_fields()
    tables = table_order(fields)
    if table is not None:
        want = table.strip().strip("[]")
        tables = tuple(t for t in tables if t.strip("[]") == want)
        if not tables:
            names = ", ".join(t.strip("[]") for t in table_order(fields) if t)
            raise ConfigurationError(f"a scenario file has no table {table!r}; its tables are "
                                     f"{names} (and the top level: no name)")
    for header in tables:
        print(header or "top level (no table header)")
        for f in (f for f in fields if f.table == header):
            what = f.type + (f", {f.unit}" if f.unit else "")
            print_wrapped(f"{f.key} ({what}; default: {f.default or 'none'}"
                          + (f"; allowed: {f.allowed}" if f.allowed else "") + f"): {f.meaning}",
                          "  ")
        print()
    print_wrapped("the documentation site's 'Simulating a scenario' page has the same "
                  "reference, and `rrins-mj examples --copy DIR` example files with every key "
                  "commented")
    return 0


def _open(name: str) -> int:
    """Open document ``name`` in the default viewer; 1 and one line if there is none."""
    path = document(name)
    try:
        opened = webbrowser.open(path.as_uri())
    except webbrowser.Error:
        opened = False
    if not opened:
        print(f"rrins-mj: no viewer to open {path.name} on this machine; it is at {path} "
              f"(or print it: `rrins-mj docs {name}`)", file=sys.stderr)
        return 1
    print(f"opened {path}")
    return 0
