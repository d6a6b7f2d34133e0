"""Failover through the real ROS graph, checked from the recorded bag.

One run of ``test_failover_short.yaml`` (faults on the real message path:
the station stops sending on a link, a relay link drops its messages, a
ground station process is killed with SIGKILL and restarted) against the
fault-free run of the same plan:

(a) quad 2 loses its uplink: it flies on a neighbour's relay and comes back;
(b) ground station 1 is killed: station 2 takes formation 1 over, hands it
    back when station 1 returns, and never do two stations command it at once;
(c) quad 6 loses its uplink and both relays: it holds, then lands, and the
    rest of formation 2 is unaffected.

Both runs fly on lockstep sim time in the per-formation layout (conftest), so the
switch and takeover times are asserted in sim time against the timeouts.
"""

from __future__ import annotations

import numpy as np

from qf_mission import load_mission

from .conftest import ROOT, FlownMission
from .flight_data import mission_time, norm, run

MISSION = load_mission(ROOT / "missions" / "test_failover_short.yaml")
UPLINK_TIMEOUT = 0.5  # [s] agent default
COMMAND_PERIOD = 0.05  # [s] 20 Hz uplink
STATUS_PERIOD = 0.1  # [s] the switch is seen in the next status
HEARTBEAT_TIMEOUT = 0.5  # [s] station default
RECOVER_HOLD = 1.0  # [s] agent default
LAND_TIMEOUT = 5.0  # [s] agent default
OUTAGE_TOLERANCE = 0.5  # [m] formation error of unaffected agents vs the fault-free run
LEG_SPEED = 2.0  # [m/s] virtual-leader speed on the track leg of the test mission
JITTER = 0.3  # [m] differences of the same flight with and without the faults' side effects
# Until the uplink is found stale the agent holds the last command, so the slot
# stands still for up to the timeout plus two command periods while the
# virtual leader moves on: the error may grow by that much, then recovers.
SWITCH_TOLERANCE = LEG_SPEED * (UPLINK_TIMEOUT + 2 * COMMAND_PERIOD) + JITTER  # [m]
SLOT_TOLERANCE = 0.5  # [m]
# The runs are on lockstep sim time (conftest.BEHAVIOUR_RUN), and the bag is stamped
# with it: a switch is seen at the first status (or heartbeat) after the timeout ran
# out, so it lies within one status period of the timeout, not later whatever the
# machine's load. The agent checks its sources every control period, a station its
# peer every command period; a message reaches the recorder at most one lockstep
# step after it was sent.
CONTROL_PERIOD = 0.01  # [s] agent default, also the lockstep step
HEARTBEAT_PERIOD = 0.1  # [s] station default (10 Hz)
RELAY_SWITCH_BOUND = UPLINK_TIMEOUT + CONTROL_PERIOD + STATUS_PERIOD + 2 * CONTROL_PERIOD  # [s]
TAKEOVER_BOUND = HEARTBEAT_TIMEOUT + COMMAND_PERIOD + HEARTBEAT_PERIOD + 2 * CONTROL_PERIOD  # [s]


def _gap_after(times: np.ndarray, after: float) -> tuple[float, float]:
    """(last time before, first time after) of the longest gap in ``times`` after ``after``."""
    t = times[times >= after]
    k = int(np.argmax(np.diff(t)))
    return float(t[k]), float(t[k + 1])


def test_a_cut_uplink_switches_to_a_relay_and_back(failover: FlownMission,
                                                   two_formations: FlownMission) -> None:
    data, clean = run(failover.bag), run(two_formations.bag)
    quad = data.quads[2]
    cut_at = 16.0 + data.clocks[1].offset
    last_direct, restored = _gap_after(quad.uplink.t, cut_at - 1.0)
    relayed = np.flatnonzero((quad.status.t > last_direct)
                             & np.char.startswith(quad.status.source.astype(str), "relay:"))
    assert relayed.size, "quad2 never flew on a relay"
    switch = float(quad.status.t[relayed[0]]) - last_direct
    print(f"quad2 on a relay {switch:.3f} s (sim time) after its last direct command")
    # the relay is taken because the uplink went stale, as soon as it did
    assert UPLINK_TIMEOUT <= switch <= RELAY_SWITCH_BOUND
    # exactly one source at a time, and never without one during the outage
    during = ((quad.status.t > last_direct + UPLINK_TIMEOUT + STATUS_PERIOD)
              & (quad.status.t < restored))
    assert set(quad.status.source[during]) <= {"relay:quad1", "relay:quad3"}
    # back on the direct link after the hysteresis
    back = np.flatnonzero((quad.status.t > restored) & (quad.status.source == "ground_station"))
    assert back.size and quad.status.t[back[0]] - restored <= RECOVER_HOLD + UPLINK_TIMEOUT + 0.5
    # same command data, same offsets: the outage changes the flight by little
    window = (16.0, 24.0)
    errors = []
    for flown in (data, clean):
        status = flown.quads[2].status
        m = mission_time(flown, 1, status.t)
        inside = (m >= window[0]) & (m <= window[1])
        errors.append(np.interp(np.linspace(*window, 80), m[inside],
                                norm(status.formation_error[inside])))
    difference = float(np.abs(errors[0] - errors[1]).max())
    assert difference < SWITCH_TOLERANCE, \
        f"quad2 formation error {difference:.2f} m off the fault-free run"


def test_b_killed_station_is_covered_by_its_peer_and_handed_back(failover: FlownMission) -> None:
    data = run(failover.bag)
    own, peer = data.stations[1], data.stations[2]
    killed_at = 28.0 + data.clocks[2].offset
    last_beat = float(own.t[own.t < killed_at + 1.0].max())
    covering_1 = np.array([1 in c for c in peer.covering])
    takeover = np.flatnonzero(covering_1 & (peer.t > last_beat))
    assert takeover.size, "station 2 never covered formation 1"
    delay = float(peer.t[takeover[0]]) - last_beat
    print(f"station 2 took formation 1 over {delay:.3f} s (sim time) after station 1's last "
          "heartbeat")
    # the peer waits for the heartbeat timeout (no takeover of a live station)
    # and takes over as soon as it runs out
    assert HEARTBEAT_TIMEOUT <= delay <= TAKEOVER_BOUND
    # station 1 came back and commands formation 1 again at the end
    assert 1 in own.covering[-1] and 1 not in peer.covering[-1]
    # formation 1 was commanded by one station at a time: on every uplink the
    # issuing station changes exactly twice (takeover, hand-back)
    for agent in MISSION.formation(1).agent_ids:
        stations = data.quads[agent].uplink.station
        changes = int(np.count_nonzero(stations[1:] != stations[:-1]))
        assert changes == 2, f"quad{agent}: issuing station changed {changes} times"
        assert "formation2/ground_station" in set(stations)
    # and formation 1 finished its mission
    for agent in MISSION.formation(1).agent_ids:
        assert norm(data.quads[agent].status.formation_error[-1]) < SLOT_TOLERANCE


def test_c_agent_without_any_source_holds_then_lands(failover: FlownMission,
                                                     two_formations: FlownMission) -> None:
    data, clean = run(failover.bag), run(two_formations.bag)
    status = data.quads[6].status
    m = mission_time(data, 2, status.t)
    modes = [str(x) for x in status.mode[m > 20.0]]
    order = [mode for k, mode in enumerate(modes) if k == 0 or mode != modes[k - 1]]
    assert order[:4] == ["tracking", "holding", "landing", "landed"], order
    held = m[(status.mode == "holding")]
    landing = m[(status.mode == "landing")]
    assert landing.min() - held.min() >= LAND_TIMEOUT - STATUS_PERIOD
    assert status.source[-1] == "none"
    assert data.quads[6].odom.position[-1, 2] < 0.1, "quad6 did not reach the ground"
    # while holding it keeps the last commanded slot and settles on it (the
    # model-following agent was trailing the moving slot when the links went)
    holding = np.flatnonzero(status.mode == "holding")
    slot = status.commanded[holding]
    np.testing.assert_allclose(slot, np.broadcast_to(slot[0], slot.shape), atol=1e-9)
    # it settles on the point it holds: the last tracked slot, which feed-forward had
    # moved on by the leader's velocity times the command's age (<= 3 m/s x 0.5 s)
    assert norm(status.position[holding[-1]] - status.reference[holding[-1]]) < 1.0
    assert norm(status.reference[holding[-1]] - slot[-1]) < 1.6
    # the rest of formation 2 is unaffected
    for agent in (4, 5, 7):
        errors = []
        for flown in (data, clean):
            s = flown.quads[agent].status
            mt = mission_time(flown, 2, s.t)
            grid = np.linspace(20.0, 45.0, 100)
            errors.append(np.interp(grid, mt, norm(s.formation_error)))
        assert np.abs(errors[0] - errors[1]).max() < OUTAGE_TOLERANCE, f"quad{agent} disturbed"
        assert data.quads[agent].status.mode[-1] == "tracking"
