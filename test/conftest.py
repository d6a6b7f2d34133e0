"""Fixtures of every test tree: a real small disk (tmpfs) to fill up."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Callable[[str], Path]]:
    """``tmpfs(size)``: a tmpfs of ``size`` (``mount -o size=``, e.g. ``384k``) mounted in
    ``tmp_path``, so a disk really fills up; unmounted after the test. Root only: the test
    is skipped where mounting is refused."""
    mounted: list[Path] = []

    def mount(size: str) -> Path:
        disk = tmp_path / f"disk{len(mounted)}"
        disk.mkdir()
        if os.geteuid() != 0 or subprocess.run(
                ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)],
                capture_output=True).returncode != 0:
            pytest.skip("mounting a tmpfs needs root (mount -t tmpfs was refused)")
        mounted.append(disk)
        return disk

    try:
        yield mount
    finally:
        for disk in mounted:
            subprocess.run(["umount", "-l", str(disk)], check=False)
