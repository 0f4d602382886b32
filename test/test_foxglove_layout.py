"""The Foxglove layouts in config/foxglove/: every topic and message path they name exists, in
an estimate bag written by `replay` (estimate layout) and in the running nodes' graph (live layout)."""

from __future__ import annotations

import json
import pathlib
import re
import time

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Nodetype

from uwb_bag.typestore import project_typestore
from uwb_eskf.replay import main as replay_main

LAYOUT_DIR = pathlib.Path(__file__).resolve().parent.parent / "config" / "foxglove"
ESTIMATE_LAYOUT = LAYOUT_DIR / "uwb_tdoa_estimate_bag.json"
LIVE_LAYOUT = LAYOUT_DIR / "uwb_tdoa_live.json"

TOPIC = re.compile(r"/[A-Za-z0-9_/]+")
# After the topic: `.field`, `[index]` / `[:]`, or a filter `{field==value}` on the current message.
PATH_STEP = re.compile(r"\.(?P<field>\w+)|\[(?P<index>-?\d+|:)\]|\{(?P<filter>\w+)==[^}]+\}")


def load_layout(path: pathlib.Path) -> dict:
    return json.loads(path.read_text())


def mosaic_panel_ids(node) -> list[str]:
    """The panel ids a layout's mosaic tree ("layout") places on screen."""
    if isinstance(node, str):
        return [node]
    return mosaic_panel_ids(node["first"]) + mosaic_panel_ids(node["second"])


def panel_references(panel_id: str, config: dict) -> list[str]:
    """The message paths (or bare topics) one panel reads."""
    kind = panel_id.split("!")[0]
    if kind == "Plot":
        paths = [path["value"] for path in config["paths"]]
        return paths + ([config["xAxisPath"]["value"]] if "xAxisPath" in config else [])
    if kind == "RawMessages":
        return [config["topicPath"]]
    if kind == "DiagnosticSummary":
        return [config["topicToRender"]]
    if kind == "3D":
        return list(config["topics"])
    raise AssertionError(f"{panel_id}: a panel kind this test does not read; teach panel_references about it")


def layout_references(layout: dict) -> list[str]:
    return [path for panel_id, config in layout["configById"].items() for path in panel_references(panel_id, config)]


def split_message_path(message_path: str) -> tuple[str, list[tuple[str, str]]]:
    """'/eskf/innovations{accepted==false}.weight'
    -> ('/eskf/innovations', [('filter', 'accepted'), ('field', 'weight')])."""
    topic = TOPIC.match(message_path)
    assert topic, f"{message_path!r}: does not start with a topic name"
    steps, position = [], topic.end()
    while position < len(message_path):
        step = PATH_STEP.match(message_path, position)
        assert step, f"{message_path!r}: cannot read {message_path[position:]!r}"
        steps.append(next((kind, value) for kind, value in step.groupdict().items() if value is not None))
        position = step.end()
    return topic.group(), steps


def path_problem(message_path: str, message_type: str, typestore) -> str | None:
    """Why `message_path` does not resolve in `message_type`, or None when every step does."""
    _, steps = split_message_path(message_path)
    current = (Nodetype.NAME, message_type)
    for kind, value in steps:
        node_kind, details = current
        if kind == "index":
            if node_kind not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                return f"{message_path}: [{value}] on a field that is not an array"
            current = details[0]
            continue
        if node_kind != Nodetype.NAME:
            return f"{message_path}: {value!r} looked up in a {details}, which has no fields"
        fields = dict(typestore.fielddefs[details][1])
        if value not in fields:
            return f"{message_path}: {details} has no field {value!r}; it has {', '.join(fields)}"
        if kind == "field":
            current = fields[value]
    return None


def unresolved_paths(layout: dict, topic_types: dict[str, str]) -> list[str]:
    typestore = project_typestore()
    problems = []
    for message_path in layout_references(layout):
        topic, _ = split_message_path(message_path)
        if topic not in topic_types:
            problems.append(f"{message_path}: no topic {topic}; there are {', '.join(sorted(topic_types))}")
        elif problem := path_problem(message_path, topic_types[topic], typestore):
            problems.append(problem)
    return problems


@pytest.mark.parametrize("path", [ESTIMATE_LAYOUT, LIVE_LAYOUT], ids=lambda path: path.name)
def test_layout_places_every_configured_panel_on_screen(path):
    layout = load_layout(path)
    placed = mosaic_panel_ids(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"]) and len(set(placed)) == len(placed)
    assert layout["configById"], "an empty layout"


def test_message_path_reader_catches_a_wrong_field_a_wrong_topic_and_an_unreadable_path():
    topic_types = {"/eskf/innovations": "uwb_tdoa_msgs/msg/TdoaInnovation"}
    layout = {"configById": {"Plot!a": {"paths": [{"value": "/eskf/innovations.mahalanobis"},
                                                  {"value": "/eskf/innovation.weight"},
                                                  {"value": "/eskf/innovations{accepted==true}.weight"},
                                                  {"value": "/eskf/innovations.header.stamp.sec"}]}}}
    problems = unresolved_paths(layout, topic_types)
    assert len(problems) == 2
    assert "has no field 'mahalanobis'" in problems[0] and "no topic /eskf/innovation;" in problems[1]
    with pytest.raises(AssertionError, match="cannot read"):
        split_message_path("/eskf/innovations..weight")


def test_marker_paths_resolve_through_arrays():
    typestore = project_typestore()
    assert path_problem("/m.markers[0].pose.position.x", "visualization_msgs/msg/MarkerArray", typestore) is None
    assert "not an array" in path_problem("/m.markers[0].pose[0]", "visualization_msgs/msg/MarkerArray", typestore)


@pytest.fixture(scope="module")
def estimate_bag(tmp_path_factory, util_data_dir):
    """The estimate bag `replay` writes for a real UTIL flight (≈3 s)."""
    directory = tmp_path_factory.mktemp("estimate")
    status = replay_main([str(util_data_dir / "0426-traj5.bag"), "--profile", "util",
                          "--anchors", str(util_data_dir / "anchors_0426.yaml"),
                          "--output", str(directory / "estimate"), "--report", str(directory / "report.json")])
    assert status == 0
    return directory / "estimate"


def test_estimate_layout_reads_only_what_an_estimate_bag_holds(estimate_bag):
    with AnyReader([estimate_bag], default_typestore=project_typestore()) as reader:
        topic_types = {connection.topic: connection.msgtype for connection in reader.connections}
        odometry = next(connection for connection in reader.connections if connection.topic == "/eskf/odometry")
        _, _, raw = next(reader.messages(connections=[odometry]))
        odometry_frame = reader.deserialize(raw, odometry.msgtype).header.frame_id
    layout = load_layout(ESTIMATE_LAYOUT)
    assert unresolved_paths(layout, topic_types) == []
    assert layout["configById"]["3D!estimate"]["followTf"] == odometry_frame


@pytest.mark.slow
def test_live_layout_reads_only_what_the_running_nodes_publish(launch_node, ros_probe, config_dir):
    launch_node("uwb_eskf", "eskf_node", params_files=[config_dir / "eskf.yaml"])
    launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"])
    layout = load_layout(LIVE_LAYOUT)
    wanted = {split_message_path(path)[0] for path in layout_references(layout)}

    def topic_types() -> dict[str, str]:
        return {name: types[0] for name, types in ros_probe.node.get_topic_names_and_types()}

    # Wait for discovery; on a timeout the comparison below names what is missing.
    deadline = time.monotonic() + 30.0
    while not wanted <= set(topic_types()) and time.monotonic() < deadline:
        ros_probe.spin_for(0.1)
    assert unresolved_paths(layout, topic_types()) == []
    map_frame = yaml.safe_load((config_dir / "eskf.yaml").read_text())["/**/eskf_node"]["ros__parameters"]["map_frame"]
    assert layout["configById"]["3D!live"]["followTf"] == map_frame
