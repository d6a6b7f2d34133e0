"""Run-time separation through the real graph: an agent holds short of a neighbour.

``test_separation_hold.yaml`` (lockstep, per-formation): quad2 loses its uplink and
both relays when the formation starts to move, so it holds where it was, then
lands; quad1's commanded slot runs on to 3 m from where quad2 holds, closer than
the mission's ``min_separation``. Checked from the bag: quad1's separation guard
engages on quad2, says so on its status (``separation_hold``, nearest neighbour
and distance), no two quadcopters ever come closer than ``min_separation / 2``
although quad1's command would have taken it there, and quad1 and quad3 end on
their slots once quad2 is down.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qf_bag.reader import read_messages
from qf_mission import load_mission

from .conftest import BEHAVIOUR_RUN, ROOT, FlownMission, bag_folder, fly, long_test
from .flight_data import norm, positions_on_grid, run

pytestmark = long_test

MISSION_FILE = "test_separation_hold.yaml"
MISSION = load_mission(ROOT / "missions" / MISSION_FILE)
SLOT_TOLERANCE = 1.0  # [m] run_mission's default --tolerance
GRID_STEP = 0.01  # [s] one lockstep step: the odometry rate


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    return fly(MISSION_FILE, bag_folder("separation", tmp_path_factory.mktemp("separation")),
               *BEHAVIOUR_RUN)


def statuses(bag: Path, agent: int) -> list[object]:
    return [m.message for m in read_messages(bag, [f"/formation1/quad{agent}/status"])]


def test_the_agent_holds_short_of_its_neighbour_and_reports_it(flown: FlownMission) -> None:
    held = [s for s in statuses(flown.bag, 1) if s.separation_hold]  # type: ignore[attr-defined]
    assert held, f"quad1 never held for separation\n{flown.stdout[-3000:]}"
    first = held[0]
    assert first.nearest_neighbour == 2  # type: ignore[attr-defined]
    assert first.nearest_neighbour_distance < MISSION.min_separation  # type: ignore[attr-defined]
    print(f"quad1 held for separation during {len(held)} statuses, engaged at "
          f"{first.nearest_neighbour_distance:.2f} m from quad2")  # type: ignore[attr-defined]
    # the others never needed to: quad3 is 12 m from both
    assert not any(s.separation_hold for s in statuses(flown.bag, 3))  # type: ignore[attr-defined]


def test_no_two_quadcopters_come_closer_than_half_the_minimum(flown: FlownMission) -> None:
    data = run(flown.bag)
    agents = sorted(data.quads)
    t0 = max(float(data.quads[a].odom.t[0]) for a in agents)
    t1 = min(float(data.quads[a].odom.t[-1]) for a in agents)
    t = np.arange(t0, t1, GRID_STEP)
    p = positions_on_grid(data, agents, t)
    d = norm(p[:, :, None, :] - p[:, None, :, :])
    d[:, np.arange(len(agents)), np.arange(len(agents))] = np.inf
    closest = float(d.min())
    # quad1's command alone would have taken it to within 3 m of quad2's hold point
    commanded = data.quads[1].status.commanded
    quad2 = positions_on_grid(data, [2], data.quads[1].status.t)[:, 0, :]
    ordered = float(norm(commanded - quad2).min())
    print(f"closest two quadcopters {closest:.2f} m apart; quad1's commanded slot came "
          f"within {ordered:.2f} m of quad2")
    assert ordered < MISSION.min_separation
    assert closest >= MISSION.min_separation / 2


def test_the_rest_of_the_formation_ends_on_its_slots_and_quad2_landed(
        flown: FlownMission) -> None:
    data = run(flown.bag)
    for agent in (1, 3):
        error = float(norm(data.quads[agent].status.formation_error[-1]))
        assert error < SLOT_TOLERANCE, f"quad{agent} ended {error:.2f} m from its slot"
    assert data.quads[2].status.mode[-1] in ("landing", "landed")
    assert data.quads[2].status.source[-1] == "none"
