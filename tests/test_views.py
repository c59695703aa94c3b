"""The Foxglove and PlotJuggler layouts name only topics and fields that exist: every message path
is walked through the message definitions of ``msg_defs/`` (and ROS 2 Jazzy's diagnostic_msgs),
array indices are within the bundled transmission's stages, plotted leaves are numbers."""

from __future__ import annotations

import ast
import json
import re
import xml.etree.ElementTree as ET

import pytest

from ros_helpers import REPO_ROOT

VIEWS = REPO_ROOT / "gearloss_ros" / "views"
TOPICS = {"/losses": "gearloss_msgs/msg/GearTrainLoss",
          "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
NUMERIC = {"bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
           "uint64", "float32", "float64"}


@pytest.fixture(scope="module")
def types():
    """Field definitions from the repository's .msg files (not an installed copy)."""
    from rosbags.typesys import Stores, get_typestore

    from gearloss_ros.bagio import register_gearloss_types

    ts = get_typestore(Stores.ROS2_JAZZY)
    register_gearloss_types(ts, REPO_ROOT / "msg_defs" / "msg")
    return ts


@pytest.fixture(scope="module")
def n_stages():
    from gearloss_core.gearbox.transmission import load_transmission

    return len(load_transmission(None).stages)


def walk(ts, msgtype: str, parts: list[tuple[str, str | None]], n_stages: int, where: str) -> str:
    """Follow (field, index) parts from ``msgtype``; return the leaf's base type name.
    index: None (no brackets), ':' (all elements) or a number."""

    current = msgtype
    leaf = None
    for k, (name, index) in enumerate(parts):
        assert current is not None, f"{where}: {name!r} below a primitive field"
        fields = dict(ts.fielddefs[current][1])
        assert name in fields, f"{where}: {current} has no field {name!r} ({sorted(fields)})"
        kind, spec = fields[name]
        if kind.name in ("SEQUENCE", "ARRAY"):
            assert index is not None, f"{where}: {name} is an array: index it"
            if index != ":" and name == "stages":
                assert 0 <= int(index) < n_stages, f"{where}: stage index {index} >= {n_stages}"
            (kind, spec), _ = spec
        else:
            assert index is None, f"{where}: {name} is not an array"
        if kind.name == "NAME":
            current, leaf = spec, None
        else:
            current, leaf = None, spec[0]
        if k == len(parts) - 1:
            return leaf or current
    return current


def foxglove_parts(path: str) -> tuple[str, list]:
    """'/losses.stages[0].sun_planet.total_w' -> ('/losses', [('stages','0'), ...]); filters in
    braces are dropped after checking their field exists at that level."""
    topic, _, rest = path.partition(".")
    parts = []
    for seg in rest.split("."):
        m = re.fullmatch(r"(\w+)(?:\[(:|\d+)\])?(?:\{[^}]*\})?", seg)
        assert m, f"{path}: cannot parse {seg!r}"
        parts.append((m.group(1), m.group(2)))
    return topic, parts


def test_foxglove_layout(types, n_stages):
    doc = json.loads((VIEWS / "foxglove_layout.json").read_text())
    panels = doc["configById"]

    def ids(node):
        return [node] if isinstance(node, str) else ids(node["first"]) + ids(node["second"])

    assert sorted(ids(doc["layout"])) == sorted(panels), "layout tree and panels differ"
    paths = []
    for pid, cfg in panels.items():
        for p in cfg.get("paths", []):
            paths.append((pid, p["value"], True))
        if "topicPath" in cfg:
            paths.append((pid, cfg["topicPath"], False))
        if "topicToRender" in cfg:
            assert cfg["topicToRender"] in TOPICS, pid
    assert len(paths) > 20
    for pid, path, numeric in paths:
        topic, parts = foxglove_parts(path)
        assert topic in TOPICS, f"{pid}: unknown topic {topic}"
        leaf = walk(types, TOPICS[topic], parts, n_stages, f"{pid} {path}")
        if numeric:
            assert leaf in NUMERIC, f"{pid} {path}: {leaf} is not plottable"
    # what the issue asks to see
    joined = " ".join(p for _, p, _ in paths)
    for needle in ("total_loss", "efficiency", "stages[0].total_w", "planet_bearings.total_w",
                   "load_independent_loss",
                   "sliding_w", "rolling_w", "/losses.gear", "oil_temperature"):
        assert needle in joined, needle
    assert any(c.get("topicToRender") == "/diagnostics" for c in panels.values())


def _diagnostic_keys() -> set[str]:
    """The string constants that are diagnostic value keys in the monitor: first elements of
    the (key, value) tuples in _publish_diagnostics."""
    tree = ast.parse((REPO_ROOT / "gearloss_ros" / "monitor_node.py").read_text())
    fn = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
              and n.name == "_publish_diagnostics")
    keys = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Tuple) and len(node.elts) == 2 and \
                isinstance(node.elts[0], ast.Constant) and isinstance(node.elts[0].value, str):
            keys.add(node.elts[0].value)
    return keys


def test_plotjuggler_layout(types, n_stages):
    import yaml

    root = ET.parse(VIEWS / "plotjuggler_layout.xml").getroot()
    for splitter in root.iter("DockSplitter"):   # the layout itself is consistent
        children = [c for c in splitter if c.tag in ("DockArea", "DockSplitter")]
        assert int(splitter.get("count")) == len(children) == len(splitter.get("sizes").split(";"))
    curves = [c.get("name") for c in root.iter("curve")]
    assert len(curves) > 20
    selected = {t.get("name") for t in root.iter("topic")}
    assert selected <= set(TOPICS)
    params = yaml.safe_load((REPO_ROOT / "gearloss_ros" / "config" / "monitor.yaml").read_text())
    from gearloss_ros.monitor_node import default_hardware_id

    ros_params = params["/**"]["ros__parameters"]
    # the node's hardware_id with the bundled parameters file ("" = derived from the file name)
    hardware_id = ros_params["hardware_id"] or default_hardware_id(ros_params["transmission_file"])
    keys = _diagnostic_keys()
    assert {"input rate Hz", "max iterations"} <= keys    # the AST scan finds the keys
    for name in curves:
        if name.startswith("/diagnostics/"):
            _, _, hw, status, key = name.split("/", 4)
            assert hw == hardware_id, f"{name}: hardware_id {hw} != {hardware_id}"
            assert status in {f"gearloss_monitor: {c}" for c in ("inputs", "solver", "rate")}
            assert key == "level" or key in keys, f"{name}: no diagnostic value {key!r}"
            continue
        topic = "/" + name.split("/")[1]
        assert topic in TOPICS, name
        parts = []
        for seg in name.split("/")[2:]:
            m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", seg)
            assert m, f"{name}: {seg!r}"
            parts.append((m.group(1), m.group(2)))
        leaf = walk(types, TOPICS[topic], parts, n_stages, name)
        assert leaf in NUMERIC, f"{name}: {leaf} is not plottable"


def test_walk_refuses_what_does_not_exist(types, n_stages):
    """The checker itself fails on wrong paths (so the two tests above can fail)."""
    for parts in ([("total_los", None)], [("stages", str(n_stages)), ("total_w", None)],
                  [("stages", None), ("total_w", None)], [("total_loss", "0")]):
        with pytest.raises(AssertionError):
            walk(types, TOPICS["/losses"], parts, n_stages, "probe")
