"""docs/faults.md is built from the fault tests' bags; without bags it says so."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from qf_analysis.fault_table import (
    EXPECTED,
    FaultRow,
    fault_rows,
    fault_table,
    merge_rows,
    table_rows,
)

ROOT = Path(__file__).resolve().parents[2]


def test_the_table_has_one_line_per_row_and_says_how_to_regenerate_it() -> None:
    rows = [FaultRow("a cut", "a relay", "0.550 s", "failover/run1"),
            FaultRow("a kill", "a takeover", "0.600 s", "failover/run1")]
    text = fault_table(rows, "python tools/fault_table.py BAGS")
    assert "| a cut | a relay | 0.550 s | `failover/run1` |" in text
    assert text.count("\n| a ") == 2
    assert "QF_FAULT_BAGS=" in text and "python tools/fault_table.py BAGS" in text


def test_folders_without_bags_give_no_rows(tmp_path: Path) -> None:
    for test in EXPECTED:
        (tmp_path / test).mkdir()
    (tmp_path / "failover" / "not_a_bag").mkdir()
    assert fault_rows(tmp_path) == []


def test_the_tool_refuses_a_missing_folder_and_an_empty_one(tmp_path: Path) -> None:
    tool = [sys.executable, str(ROOT / "tools" / "fault_table.py")]
    missing = subprocess.run([*tool, str(tmp_path / "nope")], capture_output=True, text=True)
    assert missing.returncode == 2 and "is not a folder" in missing.stderr
    empty = subprocess.run([*tool, str(tmp_path)], capture_output=True, text=True)
    assert empty.returncode == 1 and "no bag of a fault test" in empty.stderr


def test_regenerating_keeps_the_rows_of_tests_whose_bags_are_gone() -> None:
    old = [FaultRow("a cut", "a relay", "0.550 s", "failover/run1"),
           FaultRow("a full disk", "exit 3", "12 messages", "disk_full/run0")]
    new = [FaultRow("a full disk", "exit 3", "34 messages", "disk_full/run2")]
    written = table_rows(fault_table(old, "python tools/fault_table.py BAGS"))
    assert written == old
    assert merge_rows(new, written) == [old[0], new[0]]
