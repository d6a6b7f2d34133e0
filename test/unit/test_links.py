"""Behaviour of the fault-injection cut sets (qf_core.links)."""

from __future__ import annotations

from qf_core.links import change_cuts, cut_agents, unknown_agents


def test_zero_and_negative_entries_mean_no_link_cut() -> None:
    assert cut_agents([0]) == frozenset()
    assert cut_agents([0, 3, -1, 2]) == frozenset({2, 3})


def test_a_change_lists_the_links_it_cuts_and_restores_in_order() -> None:
    change = change_cuts({2, 5}, [7, 5, 3])
    assert change.cut == (3, 7)
    assert change.restored == (2,)
    assert change.now_cut == frozenset({3, 5, 7})


def test_the_same_list_again_changes_nothing() -> None:
    change = change_cuts({4}, [4, 0])
    assert (change.cut, change.restored, change.now_cut) == ((), (), frozenset({4}))


def test_entries_that_are_not_known_agents_are_named() -> None:
    assert unknown_agents([0, 2, 9, -1], known={1, 2, 3}) == [9, -1]


def test_a_change_is_announced_link_by_link() -> None:
    said: list[str] = []
    change_cuts({2}, [3]).announce(lambda m: said.append("W " + m), lambda m: said.append(
        "I " + m), "uplink to quad{}")
    assert said == ["W uplink to quad3 cut", "I uplink to quad2 restored"]
