"""The shipped Foxglove layout: generated, parseable, on topics the server advertises; the panels
that do not need the server read only recorded topics, at the contract's indices."""
from __future__ import annotations

import json
import re

from metro_ato.launch.live_view import contract_topics
from metro_ato.nodes.contract import topic
from metro_ato.view.layout import layout_path, layout_text, panels, served_only, topic_of
from metro_ato.view.topics import view_topics
from tests.conftest import REPO

ADVERTISED = {t.name for t in contract_topics("")} | {t.name for t in view_topics().values()}
PANEL_TYPES = {"Plot", "RosOut", "RawMessages"}


def test_the_checked_in_layout_is_what_the_code_generates():
    """Regenerate with `.venv/bin/python -m metro_ato.view.layout --write`."""
    assert layout_path() == REPO / "msg_config" / "foxglove_layout.json"
    assert layout_path().read_text() == layout_text()


def test_the_layout_parses_and_names_only_advertised_topics():
    doc = json.loads(layout_path().read_text())
    assert set(doc) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}

    def leaves(node):
        if isinstance(node, str):
            return [node]
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        return leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(doc["configById"])
    named = set()
    for panel_id, config in doc["configById"].items():
        assert panel_id.split("!")[0] in PANEL_TYPES
        assert config["foxglovePanelTitle"] == config["lichtblickPanelTitle"]
        for path in [p["value"] for p in config.get("paths", [])] + [
                config[k]["value"] if isinstance(config[k], dict) else config[k]
                for k in ("xAxisPath", "topicToRender", "topicPath") if k in config]:
            named.add(topic_of(path))
        if panel_id.startswith("Plot!"):
            assert config["xAxisVal"] in ("timestamp", "custom", "currentCustom")
            assert ("xAxisPath" in config) == (config["xAxisVal"] != "timestamp")
    assert named and named <= ADVERTISED
    assert named == set().union(*(p.topics for p in panels()))


def test_view_paths_name_fields_of_the_view_schemas():
    schemas = {t.name: t.schema["properties"] for t in view_topics().values()}
    for panel in panels():
        config = panel.config
        paths = [p["value"] for p in config.get("paths", [])]
        paths += [config["xAxisPath"]["value"]] if "xAxisPath" in config else []
        for path in paths:
            if topic_of(path) in schemas:
                field = path.split(".", 1)[1].removesuffix("[:]")
                assert field in schemas[topic_of(path)], path


def test_panels_that_need_no_server_read_recorded_fields_by_their_contract_index():
    """A recording has every contract topic; `data[i]` must be the field the label names."""
    view = {t.name for t in view_topics().values()}
    recorded_panels = [p for p in panels() if not p.topics & view]
    assert len(recorded_panels) == 3 and len(served_only()) == len(panels()) - 3
    for panel in recorded_panels:
        for series in panel.config.get("paths", []):
            match = re.fullmatch(r"/(\w+/\w+)\.data\[(\d+)\]", series["value"])
            field, source = re.fullmatch(r"(\w+) \((\w+/\w+)\)", series["label"]).groups()
            assert match.group(1) == source
            assert topic(source).fields[int(match.group(2))] == field
