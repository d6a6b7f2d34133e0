"""qf_analysis.loading by round trip: a small bag written with qf_bag's writer, loaded back.

Every series must come back with the counts written and the field values written,
in the documented time base (seconds since the first message read; header stamps
for odometry and status, receive times for the rest).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from synthetic_runs import SyntheticBag

from qf_analysis.data import RunData
from qf_analysis.loading import STATUS_STREAMS, Stream, load_run, stream_of
from qf_bag.writer import BagWriter

S1 = "formation1/ground_station"
N = 20
"""Messages of each series."""
DT = 0.05
"""Their period [s]."""
LAG = 0.004
"""Receive time minus header stamp of odometry and status [s]."""


def small_run(path: Path) -> Path:
    """One agent of formation 1 with every stream, a station, a leader, and relays."""
    b = SyntheticBag()
    for k in range(N):
        t = k * DT
        b.odom(1, 2, t, (k, 2 * k, 3 * k), delay=LAG)
        b.control(1, 2, t + 0.001, (k, -k, 0.5 * k, 0.25))
        b.status(1, 2, t, scheme="servo", source="ground_station" if k else "none",
                 mode="tracking" if k else "waiting", station=S1 if k else "",
                 phase="track" if k < N // 2 else "hover", command_age=0.01 * k,
                 commanded=(k, 0, 10), position=(k + 0.5, 0, 10), reference=(k, 1, 10))
        b.uplink(1, 2, t, mission_time=t - 0.25, phase="track", position=(k, 0, 10),
                 station=S1, seq=k, delay=0.002)
        b.heartbeat(1, t, covering=[1] if k % 2 else [1, 2], phase="track", mission_time=t - 0.25,
                    altitude=10.0 + k, note=f"n{k}")
        b.leader(1, t, (k, 0, 10 + k))
        relay = b.types["qf_interfaces/msg/CommandRelay"](
            header=b.header(t), relayed_by=3, relayer_position=b.point((0, 0, 0)),
            command=b.command(1, t, mission_time=t, phase="track", position=(0, 0, 0),
                              station=S1, seq=k),
            relayer_signature=b.signature("qf_interfaces/msg/CommandRelay", "relayer_signature"))
        b.add("/formation1/quad2/relay", "qf_interfaces/msg/CommandRelay", t, relay)
    return b.write(path)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> RunData:
    return load_run(small_run(tmp_path_factory.mktemp("loading") / "bag"))


def test_topics_are_counted_and_relays_not_read(run: RunData) -> None:
    assert run.topic_counts["/formation1/quad2/relay"] == ("qf_interfaces/msg/CommandRelay", N)
    assert run.topic_counts["/formation1/quad2/odom"] == ("nav_msgs/msg/Odometry", N)
    assert len(run.topic_counts) == 7
    assert "/formation1/quad2/relay" not in run.topic_stats
    count, rate, gap = run.topic_stats["/formation1/virtual_leader"]
    assert count == N and rate == pytest.approx(1 / DT) and gap == pytest.approx(DT)
    assert run.start_ns == 1_700_000_000 * 10**9
    assert run.duration == pytest.approx((N - 1) * DT + LAG)


def test_every_series_comes_back_with_its_fields(run: RunData) -> None:
    k = np.arange(N)
    t = k * DT
    q = run.quads[2]
    assert (q.agent, q.formation, q.scheme) == (2, 1, "servo")
    assert_allclose(q.odom.t, t, atol=1e-9)
    assert_allclose(q.odom.receive_t, t + LAG, atol=1e-9)
    assert_array_equal(q.odom.position, np.column_stack([k, 2 * k, 3 * k]))
    assert_allclose(q.control.t, t + 0.001, atol=1e-9)
    assert_array_equal(q.control.u, np.column_stack([k, -k, 0.5 * k, np.full(N, 0.25)]))
    s = q.status
    assert_allclose(s.t, t, atol=1e-9)
    assert s.mode.tolist() == ["waiting"] + ["tracking"] * (N - 1)
    assert s.source.tolist() == ["none"] + ["ground_station"] * (N - 1)
    assert s.station.tolist() == [""] + [S1] * (N - 1)
    assert s.phase.tolist() == ["track"] * (N // 2) + ["hover"] * (N // 2)
    assert s.scheme.tolist() == ["servo"] * N
    assert_allclose(s.command_age, 0.01 * k)
    assert_array_equal(s.commanded, np.column_stack([k, np.zeros(N), np.full(N, 10)]))
    assert_array_equal(s.reference[:, 1], np.ones(N))
    assert_array_equal(s.formation_error, np.column_stack([np.full(N, 0.5), np.zeros(N),
                                                           np.zeros(N)]))
    assert np.all(np.isnan(s.nearest_distance))
    u = q.uplink
    assert_allclose(u.t, t + 0.002, atol=1e-9)
    assert_allclose(u.stamp, t, atol=1e-9)
    assert_allclose(u.mission_time, t - 0.25)
    assert u.seq.tolist() == list(range(N)) and u.phase.tolist() == ["track"] * N
    st = run.stations[1]
    assert st.name == S1
    assert st.covering == [(1, 2) if j % 2 == 0 else (1,) for j in range(N)]
    assert st.covering_mission_time[1] == (pytest.approx(DT - 0.25),)
    assert_array_equal(st.commanded_altitude, 10.0 + k)
    assert st.note.tolist() == [f"n{j}" for j in range(N)]
    assert_array_equal(run.leaders[1].position[:, 2], 10.0 + k)
    assert run.clocks[1].offset == pytest.approx(0.25) and run.clocks[1].samples == N


def test_status_streams_leave_the_rest_empty(tmp_path: Path) -> None:
    run = load_run(small_run(tmp_path / "bag"), STATUS_STREAMS)
    q = run.quads[2]
    assert len(q.status.t) == N and len(run.stations[1].t) == N
    assert len(q.odom.t) == len(q.control.t) == len(q.uplink.t) == 0 and not run.leaders
    assert set(run.topic_stats) == {"/formation1/quad2/status",
                                    "/formation1/ground_station/status"}
    assert len(run.topic_counts) == 7
    # without uplinks the clock comes from the station's running heartbeats
    assert run.clocks[1].offset == pytest.approx(0.25)


def test_a_status_without_stamp_takes_its_receive_time(tmp_path: Path) -> None:
    b = SyntheticBag()
    b.status(1, 1, 0.0, scheme="servo", source="none", mode="waiting", station="", phase="",
             command_age=math.nan, commanded=(0, 0, 0), position=(0, 0, 0))
    b.status(1, 1, 0.5, scheme="servo", source="none", mode="waiting", station="", phase="",
             command_age=math.nan, commanded=(0, 0, 0), position=(0, 0, 0))
    unstamped = b.items[-1][3]
    unstamped.header.stamp.sec, unstamped.header.stamp.nanosec = 0, 0
    run = load_run(b.write(tmp_path / "bag"), {Stream.STATUS})
    assert_allclose(run.quads[1].status.t, [0.0, 0.5], atol=1e-9)


def test_topic_names_give_stream_formation_and_agent() -> None:
    assert stream_of("/formation2/quad5/odom") == (Stream.ODOM, 2, 5)
    assert stream_of("/formation1/ground_station/status") == (Stream.STATION, 1, 0)
    assert stream_of("/formation2/virtual_leader") == (Stream.LEADER, 2, 0)
    assert stream_of("/formation1/quad1/relay") is None
    assert stream_of("/rosout") is None


def test_a_topic_without_messages_adds_no_agent_or_station(tmp_path: Path) -> None:
    b = SyntheticBag()
    b.leader(1, 0.0, (0, 0, 10))
    path = tmp_path / "bag"
    with BagWriter(path, b.store) as bag:
        for topic, msgtype in (("/formation1/virtual_leader", "geometry_msgs/msg/PoseStamped"),
                               ("/formation2/quad4/status", "qf_interfaces/msg/AgentStatus"),
                               ("/formation2/ground_station/status",
                                "qf_interfaces/msg/GroundStationStatus")):
            bag.add_topic(topic, msgtype)
        t_ns, topic, msgtype, msg = b.items[0]
        bag.write(topic, t_ns, bytes(b.store.serialize_cdr(msg, msgtype)))
    run = load_run(path)
    assert run.topic_counts["/formation2/quad4/status"] == ("qf_interfaces/msg/AgentStatus", 0)
    assert not run.quads and not run.stations and list(run.leaders) == [1]
