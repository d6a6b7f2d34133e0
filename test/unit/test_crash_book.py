"""Which processes of a run are dead on purpose, and respawn with backoff and limit."""

from __future__ import annotations

import pytest

from qf_bringup.crashes import CrashBook


def test_an_unexpected_death_is_respawned_with_a_doubling_backoff_up_to_the_limit() -> None:
    book = CrashBook(limit=3, first_backoff=1.0, max_backoff=3.0)
    delays = []
    now = 100.0
    for _ in range(3):
        death = book.on_exit("/formation1/quad2/agent", -9, now)
        assert death.respawn_at is not None and "died unexpectedly (signal 9)" in death.line
        delays.append(death.respawn_at - now)
        assert book.expected_dead("/formation1/quad2/agent")
        assert book.due_now(death.respawn_at - 0.01) == []
        assert book.due_now(death.respawn_at) == ["/formation1/quad2/agent"]
        book.on_restart("/formation1/quad2/agent")
        assert not book.expected_dead("/formation1/quad2/agent")
        now = death.respawn_at + 5.0
    assert delays == [1.0, 2.0, 3.0]  # doubled, capped at max_backoff
    last = book.on_exit("/formation1/quad2/agent", 1, now)
    assert last.respawn_at is None and "exit code 1" in last.line
    assert "respawned 3 times already: it stays dead" in last.line
    assert book.expected_dead("/formation1/quad2/agent")


def test_a_scripted_kill_stays_dead_until_its_restart_and_is_never_respawned() -> None:
    book = CrashBook()
    book.on_kill("/recorder")
    assert book.expected_dead("/recorder") and book.due_now(1e9) == []
    book.on_restart("/recorder")
    assert not book.expected_dead("/recorder") and "/recorder" not in book.killed


def test_respawn_off_leaves_the_first_death_dead() -> None:
    death = CrashBook(limit=0).on_exit("/formation2/ground_station", -11, 0.0)
    assert death.respawn_at is None and "respawn is off" in death.line


def test_bad_respawn_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="respawn limit: expected an integer >= 0, found -1"):
        CrashBook(limit=-1)
    with pytest.raises(ValueError, match="respawn backoff"):
        CrashBook(first_backoff=4.0, max_backoff=2.0)


def test_a_process_that_stopped_for_good_is_not_respawned_whatever_the_limit() -> None:
    book = CrashBook(limit=3)
    death = book.on_exit("/recorder", 3, 5.0, stopped_for="disk full")
    assert death.respawn_at is None
    assert death.line == "[respawn] /recorder stopped: disk full (exit code 3); not respawned"
    assert book.stopped == {"/recorder": "disk full"} and book.expected_dead("/recorder")
    assert book.due_now(1e9) == [] and "/recorder" not in book.given_up
