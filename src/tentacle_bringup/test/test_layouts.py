"""
The shipped Foxglove and PlotJuggler layouts plot fields that exist.

The shipped Foxglove and PlotJuggler layouts plot fields that exist: every path names a topic
the stack publishes and a field of its message type (an array index within a known array).
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tentacle_bag import typestore
from tentacle_model.topics import KNOWN_TOPICS

LAYOUTS = Path(__file__).resolve().parents[1] / "layouts"
STORE = typestore()


def check_field(topic: str, field: str) -> None:
    assert topic in KNOWN_TOPICS, f"{topic}: not a topic of the stack"
    msgtype = KNOWN_TOPICS[topic]
    for part in field.split("."):
        name = re.sub(r"\[\d+\]$", "", part)
        fields = dict(STORE.fielddefs[msgtype][1])
        assert name in fields, f"{topic}: {msgtype} has no field {name}"
        kind, detail = fields[name]
        msgtype = detail if isinstance(detail, str) else msgtype


def foxglove_paths(layout: dict) -> list[str]:
    return [path["value"] for config in layout["configById"].values()
            for path in config.get("paths", [])]


@pytest.mark.parametrize("name", ["bench", "tentacle"])
def test_the_foxglove_layout_plots_real_fields(name):
    layout = json.loads((LAYOUTS / f"{name}.foxglove.json").read_text())
    scripts = {re.search(r'output = "([^"]+)"', node["sourceCode"]).group(1)
               for node in layout.get("userNodes", {}).values()}
    for inputs in (re.search(r"inputs = \[([^\]]*)\]", n["sourceCode"]).group(1)
                   for n in layout.get("userNodes", {}).values()):
        for topic in re.findall(r'"([^"]+)"', inputs):
            assert topic in KNOWN_TOPICS, topic
    paths = foxglove_paths(layout)
    assert len(paths) >= 6
    for path in paths:
        topic, _, field = path.partition(".")
        if topic in scripts:
            continue
        check_field(topic, field)
    # every panel placed, none missing
    assert _panel_ids(layout["layout"]) == set(layout["configById"])


def _panel_ids(tree) -> set[str]:
    return {tree} if isinstance(tree,
                                str) else _panel_ids(tree["first"]) | _panel_ids(tree["second"])


@pytest.mark.parametrize("name", ["bench", "tentacle"])
def test_the_plotjuggler_layout_plots_real_fields(name):
    root = ET.parse(LAYOUTS / f"{name}.plotjuggler.xml").getroot()
    snippets = {s.get("name") for s in root.iter("snippet")}
    sources = [e.text for tag in ("linked_source", "v1") for e in root.iter(tag)]
    curves = [c.get("name") for c in root.iter("curve")]
    assert len(curves) >= 6
    for curve in [c for c in curves if c not in snippets] + sources:
        topic = max((t for t in KNOWN_TOPICS if curve.startswith(t + "/")), key=len, default=None)
        assert topic is not None, f"{curve}: on no topic of the stack"
        check_field(topic, curve[len(topic) + 1:].replace("/", "."))
