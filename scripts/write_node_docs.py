"""Rewrite the generated parts of the repository from the node parameter table
(metro_ato/nodes/parameters.py): msg_config/<node>.yaml and the parameter tables of
docs/NODES.md. Run after changing the table; tests/nodes/test_parameter_table.py fails until
then."""
from __future__ import annotations

from pathlib import Path

from metro_ato.nodes.parameters import NODES, render_markdown_table, render_params_file

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- parameters:begin -->", "<!-- parameters:end -->"


def main() -> None:
    for node in NODES:
        path = REPO / "msg_config" / f"{node}.yaml"
        path.write_text(render_params_file(node))
        print(f"wrote {path}")
    doc = REPO / "docs" / "NODES.md"
    text = doc.read_text()
    head, rest = text.split(BEGIN, 1)
    tables = "\n\n".join(f"### `{node}` ({NODES[node].summary})\n\n{render_markdown_table(node)}"
                         for node in NODES)
    doc.write_text(f"{head}{BEGIN}\n{tables}\n{END}{rest.split(END, 1)[1]}")
    print(f"wrote {doc}")


if __name__ == "__main__":
    main()
