"""The viewer layouts (docs/foxglove/qf.json, docs/rviz/qf.rviz) and the TF tree of a run.

Both layouts must parse (the Foxglove layout is JSON, an .rviz file YAML), and
every topic they name must be one a run records: checked against the bag of the
session's two-formation run (the ``two_formations`` fixture, shared with
``test_two_formations_flight.py``, so no run of its own). The same bag must hold
``/tf`` with the body of every quadcopter and both virtual leaders under ``world``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml

from qf_bag.reader import read_messages, topics

from .conftest import ROOT, FlownMission

FOXGLOVE = ROOT / "docs" / "foxglove" / "qf.json"
RVIZ = ROOT / "docs" / "rviz" / "qf.rviz"
QUADS = {1: (1, 2, 3), 2: (4, 5, 6, 7)}
"""The quadcopters of both formations, in the paper's numbering."""
JAZZY_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
"""ROS 2 Jazzy's own tf2_msgs/msg/TFMessage (test/unit/test_tf_broadcast.py checks the build)."""
_TOPIC = re.compile(r"^(/[A-Za-z0-9_/]+?)(?:\.|$)")


def foxglove_topics(layout: dict[str, Any]) -> set[str]:
    """Topics a Foxglove layout names: 3D panels' topics and every message path's topic."""
    found: set[str] = set()
    for panel in layout["configById"].values():
        found.update(panel.get("topics", {}))
        for path in panel.get("paths", []):
            match = _TOPIC.match(path["value"])
            assert match, f"not a message path: {path['value']!r}"
            found.add(match.group(1))
    return found


def rviz_topics(config: dict[str, Any]) -> set[str]:
    """Topics of the displays of an RViz config (``Topic: {Value: ...}``)."""
    return {d["Topic"]["Value"] for d in config["Visualization Manager"]["Displays"]
            if "Topic" in d}


def test_both_layouts_parse_and_show_the_tf_tree_markers_errors_effort_and_sources() -> None:
    layout = json.loads(FOXGLOVE.read_text(encoding="utf-8"))
    panels = layout["configById"]
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot", "StateTransitions"}
    paths = [p["value"] for panel in panels.values() for p in panel.get("paths", [])]
    for f, ids in QUADS.items():
        for i in ids:
            status = f"/formation{f}/quad{i}/status"
            assert {f"{status}.formation_error.x", f"{status}.control_effort",
                    f"{status}.command_source"} <= set(paths)
    rviz = yaml.safe_load(RVIZ.read_text(encoding="utf-8"))
    classes = [d["Class"] for d in rviz["Visualization Manager"]["Displays"]]
    assert "rviz_default_plugins/TF" in classes and "rviz_default_plugins/MarkerArray" in classes
    assert rviz["Visualization Manager"]["Global Options"]["Fixed Frame"] == "world"


def test_every_topic_the_layouts_name_is_recorded_by_a_run(two_formations: FlownMission) -> None:
    recorded = topics(two_formations.bag)
    named = foxglove_topics(json.loads(FOXGLOVE.read_text(encoding="utf-8"))) | rviz_topics(
        yaml.safe_load(RVIZ.read_text(encoding="utf-8")))
    assert named - set(recorded) == set(), "named by a layout, not in the bag"
    assert all(recorded[t][1] > 0 for t in named), "a named topic without messages"


def test_a_run_records_the_tf_tree_of_every_quadcopter_and_virtual_leader(
        two_formations: FlownMission) -> None:
    bag: Path = two_formations.bag
    assert topics(bag)["/tf"][0] == "tf2_msgs/msg/TFMessage"
    frames: dict[str, int] = {}
    for m in read_messages(bag, ["/tf"]):
        for t in m.message.transforms:
            assert t.header.frame_id == "world"
            frames[t.child_frame_id] = frames.get(t.child_frame_id, 0) + 1
    expected = {f"formation{f}/quad{i}/base_link" for f, ids in QUADS.items() for i in ids} | {
        f"formation{f}/virtual_leader" for f in QUADS}
    assert set(frames) == expected
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (tf,) = [t["topic_metadata"] for t in meta["topics_with_message_count"]
             if t["topic_metadata"]["name"] == "/tf"]
    assert tf["type_description_hash"] == JAZZY_TFMESSAGE_HASH  # what ros2 bag play matches on
    assert {q["reliability"] for q in tf["offered_qos_profiles"]} == {"reliable"}
    odometry = topics(bag)["/formation1/quad1/odom"][1]
    # 20 Hz of the 100 Hz odometry: a fifth, give or take the first and last
    assert abs(frames["formation1/quad1/base_link"] - odometry / 5) <= 2
