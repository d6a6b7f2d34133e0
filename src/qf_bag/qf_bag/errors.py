"""Exceptions of qf_bag."""

from __future__ import annotations

import errno


class BagError(Exception):
    """Base of the errors raised while writing or reading a qf bag."""


class BagExistsError(BagError):
    """The bag folder (or the split to write) exists already; a recording never overwrites one."""


class BagTypeError(BagError):
    """A message type has no known definition, so it cannot be recorded or read."""


class NotABagError(BagError, ValueError):
    """The path is neither a bag folder nor an MCAP file."""


class BagInUseError(BagError):
    """A split of the bag is being written by a live recorder."""


class SplitIncompleteError(BagError):
    """An MCAP split has no usable summary: its writer did not finish it (a crash)."""


class DiskFullError(BagError, OSError):
    """The bag's file system has no room left (ENOSPC, EDQUOT): what was being written
    is not, and what was written before is kept."""


DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
"""ENOSPC and EDQUOT (Linux): no room left, on the device or in the user's quota."""

DISK_FULL_EXIT = 3
"""Exit status of a recorder that stopped because its disk is full (its split closed,
readable up to then), and of ``run_mission.py`` after such a run whose flight went well.
The run's supervisor does not respawn a recorder that exits with it: a respawn into a
full disk only loses more."""


def is_disk_full(error: BaseException) -> bool:
    """Whether ``error`` says the file system is full (ENOSPC or EDQUOT)."""
    return isinstance(error, DiskFullError) or (
        isinstance(error, OSError) and error.errno in DISK_FULL_ERRNOS)
