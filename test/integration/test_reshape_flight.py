"""A formation reshapes in flight, one quadcopter on a relay (issue 11, part 2).

``test_reshape.yaml`` flies formation 1 through a ``reshape`` leg: in 8 s its
slots fly from the paper's triangle into an equilateral triangle of side 20 m,
while quad 2's uplink is cut, so quad 2 takes the new offsets from a
neighbour's relay. The run is in lockstep sim time: what it checks does not
depend on the machine's load.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from qf_bag.reader import read_messages

from .conftest import FlownMission, fly
from .flight_data import mission_time, run

MISSION = "test_reshape.yaml"
SIDE = 20.0  # [m] of the triangle flown into
SHAPE_TOLERANCE = 0.5  # [m] on every side at the end of the hover
MIN_SEPARATION = 5.0  # [m] the mission's
RESHAPE = (15.0, 23.0)  # [s; mission time] the reshape leg


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    return fly(MISSION, tmp_path_factory.mktemp("bags"), "--clock", "lockstep")


def test_the_formation_flies_into_the_new_shape_on_its_slots(flight: FlownMission) -> None:
    assert flight.returncode == 0, flight.stdout + flight.stderr  # every quad on its slot
    data = run(flight.bag)
    final = {a: data.quads[a].odom.position[-1] for a in (1, 2, 3)}
    sides = [float(np.linalg.norm(final[a] - final[b]))
             for a, b in itertools.combinations((1, 2, 3), 2)]
    print(f"sides after the reshape: {[round(s, 3) for s in sides]} m")
    assert sides == pytest.approx([SIDE] * 3, abs=SHAPE_TOLERANCE)
    summary = json.loads((flight.bag / "summary.json").read_text())
    print(f"minimum distance between quadcopters: {summary['min_distance']:.2f} m")
    assert summary["min_distance"] >= MIN_SEPARATION


def test_the_quad_on_a_relay_reshapes_with_the_rest(flight: FlownMission) -> None:
    data = run(flight.bag)
    status = data.quads[2].status
    t = mission_time(data, 1, status.t)
    during = (t > RESHAPE[0]) & (t < RESHAPE[1])
    assert during.any()
    assert set(status.source[during].astype(str)) <= {"relay:quad1", "relay:quad3"}
    # its commanded slot moved during the reshape: the new offsets came by relay
    moved = np.linalg.norm(status.commanded[during][-1] - status.commanded[during][0])
    assert moved > 5.0


def test_status_and_bag_show_the_shape_in_force(flight: FlownMission) -> None:
    shapes = [item.message.shape for item in
              read_messages(flight.bag, ["/formation1/ground_station/status"])]
    assert shapes[0] == "mission" and shapes[-1] == "triangle"
    last = None
    for item in read_messages(flight.bag, ["/formation1/quad1/uplink"]):
        last = item.message
    assert last is not None and last.shape == "triangle"
    assert list(last.members) == [1, 2, 3] and len(last.offsets) == 3
