"""Links cut by fault injection: the sets behind ``cut_uplinks`` and ``cut_relays_from``.

A node holds the agents whose link is cut; a parameter change gives the new list
(0 or any number below 1 stands for "none", so that the list is never empty and
ROS keeps its integer-array type). This module says which links the change cuts
and which it restores, for the node to log. It does not import rclpy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LinkChange:
    """What a new cut list changes.

    :param cut: agents whose link the change cuts, ascending.
    :param restored: agents whose link the change restores, ascending.
    :param now_cut: every agent whose link is cut after the change.
    """

    cut: tuple[int, ...]
    restored: tuple[int, ...]
    now_cut: frozenset[int]

    def announce(self, warn: Callable[[str], Any], inform: Callable[[str], Any],
                 link: str) -> None:
        """Say each link cut (``warn``) and restored (``inform``).

        :param link: the link's name with ``{}`` for the agent, e.g. ``uplink to quad{}``.
        """
        for agent in self.cut:
            warn(f"{link.format(agent)} cut")
        for agent in self.restored:
            inform(f"{link.format(agent)} restored")


def cut_agents(values: Iterable[int]) -> frozenset[int]:
    """The agents named by a cut list: its entries >= 1 (global quadcopter numbers)."""
    return frozenset(int(v) for v in values if int(v) > 0)


def unknown_agents(values: Iterable[int], known: Iterable[int]) -> list[int]:
    """Entries of a cut list that are neither 0 (none) nor one of the ``known`` agents."""
    agents = set(known)
    return [int(v) for v in values if int(v) and int(v) not in agents]


def change_cuts(current: Iterable[int], values: Iterable[int]) -> LinkChange:
    """Compare the cut set ``current`` with the new cut list ``values``.

    :param current: agents whose link is cut now.
    :param values: the new parameter value (entries below 1 mean none).
    :return: the links cut and restored, and the new cut set.
    """
    before, after = frozenset(current), cut_agents(values)
    return LinkChange(tuple(sorted(after - before)), tuple(sorted(before - after)), after)
