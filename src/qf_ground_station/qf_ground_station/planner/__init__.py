from .mission import MissionError, load_mission
from .separation import footprint, footprints_overlap

__all__ = ["MissionError", "footprint", "footprints_overlap", "load_mission"]
