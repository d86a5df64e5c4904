"""The Foxglove/Lichtblick layout shipped as msg_config/foxglove_layout.json, generated here.

`python -m metro_ato.view.layout --write` rewrites the file; tests/view/test_layout.py fails when
the file and this code differ. The layout is for the root namespace. Panels on the decoded view
(`/view/...`) need the server (`run_ato.py --foxglove` or `replay.py RUN.mcap --foxglove`);
the others read the recorded topics themselves (indices taken from the topic contract), so
they work in a recording opened as a file too (`served_only()` names the others).
"""
from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from metro_ato.view.topics import view_topics

TITLE_KEYS = ("foxglovePanelTitle", "lichtblickPanelTitle")  # Foxglove, Lichtblick


@dataclass(frozen=True)
class Series:
    """One plotted message path and its legend label."""
    path: str
    label: str


@dataclass(frozen=True)
class Panel:
    """One panel: its id (`Type!name`), title and config."""
    id: str
    title: str
    config: dict[str, Any] = field(default_factory=dict)

    def document(self) -> dict[str, Any]:
        return {**self.config, **{key: self.title for key in TITLE_KEYS}}

    @property
    def topics(self) -> set[str]:
        """The topics the panel reads."""
        paths = [p["value"] for p in self.config.get("paths", ())]
        paths += [self.config[k]["value"] if isinstance(self.config[k], dict) else self.config[k]
                  for k in ("xAxisPath", "topicToRender", "topicPath") if k in self.config]
        return {topic_of(p) for p in paths}


def topic_of(path: str) -> str:
    """The topic of a message path: '/view/train.v_mps' -> '/view/train'."""
    return path.split(".", 1)[0].split("[", 1)[0]


def _recorded(topic: str, field_name: str) -> str:
    """`/topic.data[i]` of a table field, its index from the topic contract."""
    from metro_ato.nodes.contract import topic as contract_topic
    fields = contract_topic(topic).fields
    return f"/{topic}.data[{fields.index(field_name)}]"


def plot(name: str, title: str, series: list[Series], x_path: str | None = None,
         current: bool = False) -> Panel:
    """A Plot panel: over time (the log time, simulated time), or over `x_path` (accumulated;
    `current`: the arrays of the latest message)."""
    config: dict[str, Any] = {
        "paths": [{"value": s.path, "enabled": True, "timestampMethod": "receiveTime",
                   "label": s.label} for s in series],
        "showLegend": True, "legendDisplay": "floating", "showPlotValuesInLegend": True,
        "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": x_path is None,
        "xAxisVal": "timestamp" if x_path is None else ("currentCustom" if current
                                                        else "custom"),
        "sidebarDimension": 240,
    }
    if x_path is not None:
        config["xAxisPath"] = {"value": x_path, "enabled": True}
    return Panel(f"Plot!{name}", title, config)


def panels() -> list[Panel]:
    """Every panel of the layout."""
    topics = view_topics()
    train, line = topics["train"].name, topics["line"].name
    return [
        plot("speed_over_distance", "Speed, reference and limits over distance (view)", [
            Series(f"{train}.v_mps", "v_mps"), Series(f"{train}.v_ref_mps", "v_ref_mps"),
            Series(f"{train}.safety_limit_mps", "safety limit"),
            Series(f"{train}.ebi_mps", "EBI"), Series(f"{train}.line_limit_mps", "line limit")],
            x_path=f"{train}.s_m"),
        plot("plan_over_distance", "Plan under the limits, whole interval (view)", [
            Series(f"{line}.plan_v_mps[:]", "plan v_mps"),
            Series(f"{line}.safety_mps[:]", "safety limit"), Series(f"{line}.ebi_mps[:]", "EBI"),
            Series(f"{line}.line_mps[:]", "line limit")],
            x_path=f"{line}.s_m[:]", current=True),
        plot("time_distance", "Time-distance diagram (view)", [
            Series(f"{train}.line_position_m", "train"),
            Series(f"{train}.ref_line_position_m", "reference")]),
        plot("speed_over_time", "Speed and reference over time (recorded topics)", [
            Series(_recorded("train/state", "v_mps"), "v_mps (train/state)"),
            Series(_recorded("train/command", "v_ref_mps"), "v_ref_mps (train/command)")]),
        plot("speed_error", "Speed error v - v_ref (view)", [
            Series(f"{train}.speed_error_mps", "speed_error_mps")]),
        plot("acceleration", "Commanded and actual acceleration (recorded topics)", [
            Series(_recorded("train/command", "a_cmd_mps2"), "a_cmd_mps2 (train/command)"),
            Series(_recorded("train/state", "actuator_mps2"), "actuator_mps2 (train/state)"),
            Series(_recorded("train/state", "a_mps2"), "a_mps2 (train/state)")]),
        plot("energy", "Traction energy since the departure (view)", [
            Series(f"{train}.energy_kJ", "energy_kJ")]),
        Panel("RosOut!events", "Events and statuses (view)",
              {"searchTerms": [], "minLogLevel": 1, "topicToRender": topics["events"].name}),
        Panel("RawMessages!train_status", "Train status (recorded topic)",
              {"topicPath": "/train/status", "diffEnabled": False, "diffMethod": "custom",
               "diffTopicPath": "", "showFullMessageForDiff": False}),
    ]


def _split(first: Any, second: Any, direction: str, percent: float) -> dict[str, Any]:
    return {"first": first, "second": second, "direction": direction,
            "splitPercentage": percent}


def layout() -> dict[str, Any]:
    """The layout document (Foxglove's and Lichtblick's layout file format)."""
    by_name = {p.id.split("!", 1)[1]: p.id for p in panels()}
    left = _split(by_name["speed_over_distance"],
                  _split(by_name["plan_over_distance"], by_name["time_distance"], "row", 50),
                  "column", 55)
    right = _split(_split(by_name["speed_over_time"], by_name["speed_error"], "column", 50),
                   _split(_split(by_name["acceleration"], by_name["energy"], "column", 50),
                          _split(by_name["events"], by_name["train_status"], "row", 60),
                          "column", 60),
                   "column", 45)
    return {"configById": {p.id: p.document() for p in panels()}, "globalVariables": {},
            "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": _split(left, right, "row", 55)}


def layout_text() -> str:
    """The layout file's text."""
    return json.dumps(layout(), indent=2) + "\n"


def served_only() -> list[str]:
    """Titles of the panels that need the server (they read the decoded view)."""
    view = {t.name for t in view_topics().values()}
    return [p.title for p in panels() if p.topics & view]


def layout_path() -> Path:
    """msg_config/foxglove_layout.json beside the topic contract."""
    from metro_ato.nodes.contract import contract_path
    return contract_path().parent / "foxglove_layout.json"


def main(argv: list[str] | None = None) -> int:
    """Print the layout, or `--write` it to msg_config/foxglove_layout.json."""
    p = argparse.ArgumentParser(prog="python -m metro_ato.view.layout",
                                description=main.__doc__)
    p.add_argument("--write", action="store_true")
    args = p.parse_args(argv)
    if args.write:
        layout_path().write_text(layout_text())
        print(f"wrote {layout_path()}")
    else:
        print(layout_text(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
