"""The split files of a rosbag2 bag folder: their names, their order, who writes them.

rosbag2 stores a bag as a folder holding ``metadata.yaml`` and one or more storage
files, the splits, named ``<folder>_<k>.mcap`` for k = 0, 1, ... in recording order
and listed in ``metadata.yaml`` (``relative_file_paths``, ``files``). A recorder
restarted into the folder of its run writes the next split, so a crash costs the
time until the restart, not the run.

A split is locked (``flock``, exclusive) for as long as a writer has it open, and
the kernel drops the lock when the writer's process ends, however it ends. A split
that is locked is being recorded: recovery and appending leave such a folder alone.
"""

from __future__ import annotations

import fcntl
import re
from pathlib import Path
from typing import BinaryIO

from .errors import BagInUseError

MCAP_SUFFIX = ".mcap"
"""Suffix of an MCAP split; files kept aside (``.mcap.damaged``) do not end in it."""

_INDEX = re.compile(r"_(\d+)$")


def split_path(bag: Path, index: int) -> Path:
    """The file of split ``index`` of the bag folder ``bag``: ``bag/<bag name>_<index>.mcap``."""
    return bag / f"{bag.name}_{index}{MCAP_SUFFIX}"


def split_index(file: Path) -> int | None:
    """The k of ``<name>_<k>.mcap``; ``None`` for a file without one (``<name>.mcap``)."""
    match = _INDEX.search(file.stem)
    return int(match.group(1)) if match else None


def split_files(bag: Path) -> list[Path]:
    """The MCAP files of the folder ``bag``, in split order (a file without index first)."""
    files = [p for p in bag.glob(f"*{MCAP_SUFFIX}") if p.is_file()]
    return sorted(files, key=lambda p: (-1 if (k := split_index(p)) is None else k, p.name))


def next_split(bag: Path) -> int:
    """Index of the split a writer appending to ``bag`` creates: one past the last.

    A file without index (``<name>.mcap``, as rosbags' own writer names it) counts
    as split 0; an empty or missing folder starts at 0.
    """
    if not bag.is_dir():
        return 0
    indices = [split_index(p) for p in split_files(bag)]
    return max((0 if k is None else k for k in indices), default=-1) + 1


def lock_split(stream: BinaryIO) -> None:
    """Mark the split open in ``stream`` as being written, until the stream is closed.

    :raises BagInUseError: when another writer holds it.
    """
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError as error:
        raise BagInUseError(f"{stream.name}: another recorder is writing it") from error


def split_in_use(file: Path) -> bool:
    """Whether a live writer (this process included) holds ``file`` open for writing."""
    try:
        with file.open("rb") as stream:
            fcntl.flock(stream.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except FileNotFoundError:
        return False
    return False


def check_not_in_use(bag: Path) -> None:
    """Refuse a bag folder that a recorder is still writing.

    :raises BagInUseError: naming the split being recorded.
    """
    busy = [p.name for p in split_files(bag) if split_in_use(p)]
    if busy:
        raise BagInUseError(
            f"{bag}: {', '.join(busy)} is being recorded by a running recorder; "
            "try again when it has stopped"
        )
