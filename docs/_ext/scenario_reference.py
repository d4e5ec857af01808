"""The ``scenario-reference`` directive: the scenario TOML reference, table by table.

Every row comes from the loader's own field table (:data:`rrins_mj.io.scenario_fields.FIELDS`,
with the keys of each registered fault type, :func:`~rrins_mj.io.scenario_fields.all_fields`),
so the reference lists exactly the keys the loader accepts, with their types, units,
defaults and ranges, whenever the site is built.

Usage in a MyST page::

    ```{scenario-reference}
    ```
"""

from __future__ import annotations

from pathlib import Path

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import make_id

from rrins_mj.io.scenario_fields import Field, all_fields, table_order
from rrins_mj.sensors.faults import FAULT_TYPES, fault_class

#: What each table is, a sentence before its keys (a table not listed gets none).
TABLE_INTROS = {
    "": "Keys outside any table.",
    "[[stops]]": "One table per stop, in the order the gimbal makes them; at least one.",
    "[earth]": "The site: gravity, Earth rate and latitude (MuJoCo's gravity and the gyros' "
               "Earth rate). Each model takes only the keys it uses.",
    "[errors]": "The sensor errors: a preset and the keys that override it. A key \"per "
                "sensor\" takes one number for every sensor or a list with one per sensor; a "
                "key \"(n, 3) per axis\" takes one [x, y, z] row per sensor, or one number "
                "for all.",
    "[[errors.faults]]": "One table per sensor fault (default: none). The first keys are "
                         "common to every fault; the others belong to one fault type and "
                         "sensor kind.",
    "[platform]": "The MuJoCo simulation of the gimbal.",
    "[base_motion]": "What the gimbal's base does (default: it stands still); the terms "
                     "below are arrays of tables in it, summed per axis.",
    "[gimbal]": "The imperfections of a real gimbal (default: the nominal one).",
}
#: The columns of a table and their relative widths.
_COLUMNS = (("Key", 24), ("Value", 26), ("Default", 16), ("Meaning", 34))
#: The styles of the reference tables and of the page's command-line output (class
#: ``scenario-console``), in docs/_ext/static/.
_CSS = "scenario_reference.css"


def _text_or_literal(text: str) -> nodes.Node:
    """A TOML value (a number, a quoted text, a list) as code; words as text."""
    value = text.startswith(('"', "[")) or text.lstrip("-").replace(".", "", 1).isdigit()
    return nodes.literal(text, text) if value else nodes.Text(text)


def _entry(*paragraphs: list[nodes.Node]) -> nodes.entry:
    entry = nodes.entry()
    for children in paragraphs:
        if children:
            para = nodes.paragraph()
            para.extend(children)
            entry += para
    return entry


def _value_cell(f: Field) -> nodes.entry:
    """The type and unit, then what is allowed: the choices, the range, in words."""
    kind = [nodes.Text(f"{f.type}, {f.unit}" if f.unit else f.type)]
    allowed: list[nodes.Node] = []
    for i, choice in enumerate(f.choices):
        if i:
            allowed.append(nodes.Text(" | "))
        allowed.append(nodes.literal(f'"{choice}"', f'"{choice}"'))
    for text in (f.range_text, f.allowed_text):
        if text:
            if allowed:
                allowed.append(nodes.Text("; "))
            allowed.append(nodes.Text(text))
    return _entry(kind, allowed)


def _table(rows: list[Field]) -> nodes.table:
    table = nodes.table(classes=["scenario-reference"])
    group = nodes.tgroup(cols=len(_COLUMNS))
    table += group
    for _, width in _COLUMNS:
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    row = nodes.row()
    for name, _ in _COLUMNS:
        row += _entry([nodes.Text(name)])
    head += row
    group += head
    body = nodes.tbody()
    for f in rows:
        row = nodes.row()
        row += _entry([nodes.literal(f.key, f.key)])
        row += _value_cell(f)
        row += _entry([_text_or_literal(f.default)])
        row += _entry([nodes.Text(f.meaning)])
        body += row
    group += body
    return table


def _fault_types() -> str:
    """The registered fault types, and those that take no keys of their own, in words."""
    bare = [name for name in FAULT_TYPES if not fault_class(name).toml]
    text = f" The fault types: {', '.join(FAULT_TYPES)}"
    return text + (f" ({', '.join(bare)}: no keys of its own)." if bare else ".")


class ScenarioReference(SphinxDirective):
    """One section per TOML table of a scenario, each a table of its keys."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        fields = all_fields()
        out: list[nodes.Node] = []
        for header in table_order(fields):
            title = header or "Top level"
            section = nodes.section(ids=[make_id(self.env, self.state.document, "scenario",
                                                 title)])
            heading = nodes.title()
            heading += nodes.literal(title, title) if header else nodes.Text(title)
            section += heading
            intro = TABLE_INTROS.get(header, "")
            if header == "[[errors.faults]]":
                intro += _fault_types()
            if intro:
                section += nodes.paragraph(text=intro)
            section += _table([f for f in fields if f.table == header])
            out.append(section)
        return out


def _add_static(app: Sphinx) -> None:
    app.config.html_static_path.append(str(Path(__file__).parent / "static"))


def setup(app: Sphinx) -> dict[str, object]:
    """Register the directive and its style sheet."""
    app.add_directive("scenario-reference", ScenarioReference)
    app.connect("builder-inited", _add_static)
    app.add_css_file(_CSS)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
