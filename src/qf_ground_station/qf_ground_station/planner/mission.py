"""Transitional: the old home of the mission loader and model.

The loader is now :mod:`.mission_file`, the model :mod:`.model`; import both
from :mod:`qf_ground_station.planner`.  This module only keeps the importers
outside the planner that have not moved yet working (the bag metrics and the
integration tests import ``load_mission`` and ``MissionError`` from here);
delete it once none is left.  No planner module imports it.
"""

from qf_ground_station.planner import Mission, MissionError, load_mission, parse_mission

__all__ = ['Mission', 'MissionError', 'load_mission', 'parse_mission']
