"""Checks of a mission as a whole: start positions and the sampled plan geometry.

:func:`~.mission_file.parse_mission` builds the mission from the file field by
field, then calls :func:`check_plan` on the result, before it reads the faults.
The plan checks sample every formation's virtual leader (VL) on the common
mission-time grid :func:`~.separation.plan_times` (all formations concurrently
from t = 0; a finished formation holds its end point) and refuse the mission
when

1. two quadcopters start closer than ``mission.min_separation``;
2. a commanded slot (VL position + offset) is at or below the ground (z <= 0);
3. two slots of any formations come closer than ``mission.min_separation``
   (:func:`~.separation.min_slot_distance`);
4. the footprints of two formations overlap while their altitude bands are
   closer than ``mission.min_altitude_separation``
   (:func:`~.separation.check_altitude_separation`);
5. with a ``mission.geofence``: a quadcopter starts outside it, or its slot
   leaves it at a sampled time (the message names formation, agent and time).

The message names the fields, as the loader's do: ``formations[i].plan`` for
the formations concerned, ``formations[i].agents[j].initial_position`` for a
start position.  Positions are in metres in the ``world`` frame (ENU, z up),
times in seconds of mission time.

This module does not import rclpy.
"""

from __future__ import annotations

import numpy as np

from qf_mission import separation
from qf_mission.model import AgentSpec, Mission, MissionError
from qf_mission.virtual_leader import VirtualLeaderTrajectory


def check_plan(mission: Mission) -> None:
    """Refuse a mission whose start positions or sampled plan break the separations.

    :param mission: a mission whose fields are valid (as the loader builds it).
    :raises MissionError: on the first problem, in the order of the module
        docstring; ``error.source`` is ``mission.source``.
    """
    _check_initial_positions(mission)
    if mission.planned().formations:  # interactive formations: their goals are checked
        _check_plan_geometry(mission)  # when the station gets them
    _check_geofence(mission)


def _refuse(mission: Mission, path: str, detail: str) -> MissionError:
    return MissionError(mission.source, path, detail)


def _check_initial_positions(mission: Mission) -> None:
    """No two quadcopters start closer than min_separation (every pair of the mission)."""
    paths: list[str] = []
    agents: list[AgentSpec] = []
    for f_index, formation in enumerate(mission.formations):
        for a_index, agent in enumerate(formation.agents):
            paths.append(f'formations[{f_index}].agents[{a_index}].initial_position')
            agents.append(agent)
    close = separation.first_close_pair([agent.initial_position for agent in agents],
                                        mission.min_separation)
    if close is not None:
        i, j, gap = close
        raise _refuse(mission, paths[i], f'expected at least mission.min_separation = '
                      f'{mission.min_separation:g} m from every other initial '
                      f'position, found {gap:.3g} m from quadcopter {agents[j].id} '
                      f'({paths[j]})')


def _check_plan_geometry(mission: Mission) -> None:
    """Sampled checks: slots above ground, slot separation, altitude separation (of the
    planned formations; paths name their index in the whole mission)."""
    index_of = {formation.id: i for i, formation in enumerate(mission.formations)}
    mission = mission.planned()
    times = separation.plan_times(mission, mission.sample_dt)
    for formation in mission.formations:
        positions = VirtualLeaderTrajectory(formation).sample_many(times)
        lowest = positions[:, 2] + float(np.min(formation.offsets[:, 2]))
        k = int(np.argmin(lowest))
        if lowest[k] <= 0.0:
            raise _refuse(mission, f'formations[{index_of[formation.id]}].plan',
                          f'expected every commanded slot above the ground (z > 0), found '
                          f'z = {lowest[k]:.3g} m at t = {times[k]:.6g} s')

    closest = separation.min_slot_distance(mission, mission.sample_dt)
    if closest.agents is not None and closest.distance < mission.min_separation:
        assert closest.formations is not None
        paths = ', '.join(f'formations[{index_of[f]}].plan' for f in closest.formations)
        raise _refuse(mission, paths, f'expected slots at least mission.min_separation = '
                      f'{mission.min_separation:g} m apart at every sampled time, found '
                      f'quadcopters {closest.agents[0]} and {closest.agents[1]} '
                      f'{closest.distance:.3g} m apart at t = {closest.time:.6g} s')

    conflict = separation.check_altitude_separation(mission, mission.sample_dt)
    if conflict is not None:
        paths = ', '.join(f'formations[{index_of[f]}].plan' for f in conflict.formations)
        raise _refuse(mission, paths, f'expected formations whose footprints overlap to be at '
                      f'least mission.min_altitude_separation = '
                      f'{mission.min_altitude_separation:g} m apart in height, found footprints '
                      f'of formations {conflict.formations[0]} and {conflict.formations[1]} '
                      f'overlapping at t = {conflict.time:.6g} s with a vertical gap of '
                      f'{conflict.vertical_gap:.3g} m between their slots')


def _check_geofence(mission: Mission) -> None:
    """Start positions and every sampled slot of a planned formation inside the
    mission's geofence."""
    fence = mission.geofence
    if fence is None:
        return
    planned = mission.planned()
    times = (separation.plan_times(planned, mission.sample_dt) if planned.formations
             else np.zeros(0))
    for f_index, formation in enumerate(mission.formations):
        for a_index, agent in enumerate(formation.agents):
            if not fence.contains(agent.initial_position):
                raise _refuse(mission, f'formations[{f_index}].agents[{a_index}].'
                              'initial_position',
                              f'expected a start inside the geofence ({fence.describe()}), '
                              f'found quadcopter {agent.id} at '
                              f'{list(agent.initial_position)} m')
    for f_index, formation in enumerate(mission.formations):
        if formation.interactive:
            continue
        positions = VirtualLeaderTrajectory(formation).sample_many(times)
        for agent in formation.agents:
            slots = positions + np.asarray(agent.offset)
            for k, slot in enumerate(slots):
                if not fence.contains(slot):
                    raise _refuse(mission, f'formations[{f_index}].plan',
                                  f'expected every slot inside the geofence '
                                  f'({fence.describe()}), found formation {formation.id} '
                                  f'quadcopter {agent.id} at '
                                  f'{np.round(slot, 3).tolist()} m at t = {times[k]:.6g} s')
