"""The split files of a rosbag2 bag folder: their names, their order, who writes them.

rosbag2 stores a bag as a folder holding ``metadata.yaml`` and one or more storage
files, the splits, named ``<folder>_<k>.mcap`` for k = 0, 1, ... in recording order
and listed in ``metadata.yaml`` (``relative_file_paths``, ``files``). A recorder
restarted into the folder of its run writes the next split, so a crash costs the
time until the restart, not the run.

A split is locked (``flock``, exclusive) for as long as a writer has it open, and
the kernel drops the lock when the writer's process ends, however it ends. A split
that is locked is being recorded: recovery and appending leave such a folder alone.

Parts. A process that produces fast topics (odometry, control) writes them itself
into its part of the run's bag, ``<bag>/parts/<name>_<k>.mcap`` (k = 0, then one
more for each restart of the process), locked the same way. Parts are kept in a
sub-folder so that nothing that reads or repairs a rosbag2 folder takes them for
splits while the run goes on: rosbag2 and rosbags read the files that
``metadata.yaml`` lists, and :func:`split_files` looks at the folder itself only.
At the end of the run :func:`qf_bag.join.join_bag` joins the splits and the parts
into one split, ``<bag>/<bag>_0.mcap``, and removes ``parts/``; the folder may be
created by either, the recorder or the first part.

Ids. MCAP numbers schemas and channels per file (u16). The join copies chunks
unchanged, so no two writers of a run may give one id to different channels: the
recorder's split k takes ids from :func:`split_ids` (``k mod 8`` times 4096 up), a
part claims blocks of 256 ids from 32768 up, each by creating its marker
``parts/ids/<block>`` (:func:`claim_ids`, atomic between processes); a writer that
needs more claims another block. When every block is claimed the ids may clash,
and the join renumbers (:mod:`qf_bag.join`).
"""

from __future__ import annotations

import fcntl
import os
import re
from pathlib import Path
from typing import BinaryIO

from .errors import BagInUseError

MCAP_SUFFIX = ".mcap"
"""Suffix of an MCAP split; files kept aside (``.mcap.damaged``) do not end in it."""

RESERVE_SUFFIX = ".reserve"
"""Of a writer's reserve, ``.<file>.reserve`` (:func:`reserve_path`)."""
PARTS_DIR = "parts"
"""Sub-folder of a bag folder holding the parts, until they are joined."""
IDS_DIR = "ids"
"""Sub-folder of ``parts/`` holding the claims of id blocks."""
SPLIT_ID_BLOCK = 4096
"""Ids of one recorder split [count]."""
SPLIT_ID_BLOCKS = 8
"""Recorder splits with ids of their own; split k takes block ``k mod 8``."""
PART_ID_FIRST = SPLIT_ID_BLOCK * SPLIT_ID_BLOCKS
"""First id of the parts' blocks (32768)."""
PART_ID_BLOCK = 256
"""Ids of one claimed block [count]."""
PART_ID_BLOCKS = (0x10000 - PART_ID_FIRST) // PART_ID_BLOCK
"""Blocks the parts claim from (128)."""

_INDEX = re.compile(r"_(\d+)$")
_PART_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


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


def reserve_path(file: Path) -> Path:
    """Where the writer of ``file`` keeps room to finish it on a full disk
    (:class:`qf_bag.writer.Reserve`): ``.<name>.reserve`` beside it."""
    return file.with_name(f".{file.name}{RESERVE_SUFFIX}")


def drop_stale_reserves(bag: Path) -> int:
    """Delete the reserves of the bag folder ``bag`` (and of its parts) whose writer is
    gone (killed: it never gave its room back); the bytes freed."""
    freed = 0
    for folder in (bag, parts_folder(bag)):
        for reserve in folder.glob(f".*{MCAP_SUFFIX}{RESERVE_SUFFIX}"):
            owner = reserve.with_name(reserve.name[1:].removesuffix(RESERVE_SUFFIX))
            if not split_in_use(owner):
                try:
                    size = reserve.stat().st_size
                    reserve.unlink()
                except FileNotFoundError:  # its writer gave it back meanwhile
                    continue
                freed += size
    return freed


def sync_folder(folder: Path) -> None:
    """Make the names in ``folder`` durable (``fsync`` of the folder itself)."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


# --------------------------------------------------------------------------
# Parts
# --------------------------------------------------------------------------

def parts_folder(bag: Path) -> Path:
    """``bag/parts``: where the producing processes write their parts."""
    return bag / PARTS_DIR


def check_part_name(name: str) -> None:
    """Refuse a part name that is not a plain file name.

    :raises ValueError: naming what was expected.
    """
    if not _PART_NAME.fullmatch(name):
        raise ValueError(f"part name: expected letters, digits, '_', '.', '-' (not first), "
                         f"found {name!r}")


def part_path(bag: Path, name: str, index: int) -> Path:
    """Part ``index`` of the process ``name``: ``bag/parts/<name>_<index>.mcap``."""
    return parts_folder(bag) / f"{name}_{index}{MCAP_SUFFIX}"


def part_files(bag: Path) -> list[Path]:
    """The parts of the bag folder ``bag`` waiting to be joined, by name."""
    folder = parts_folder(bag)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob(f"*{MCAP_SUFFIX}") if p.is_file())


def next_part(bag: Path, name: str) -> int:
    """Index of the next part of the process ``name`` (0 for its first)."""
    taken = [split_index(p) for p in part_files(bag)
             if p.stem.rpartition("_")[0] == name]
    return max((k for k in taken if k is not None), default=-1) + 1


def holds_only_parts(bag: Path) -> bool:
    """Whether the folder ``bag`` holds nothing but ``parts/``: parts started before the
    recorder, which then records into it as into a new folder."""
    return bag.is_dir() and all(p.name == PARTS_DIR for p in bag.iterdir())


def check_parts_not_in_use(bag: Path) -> None:
    """Refuse a bag folder whose parts a process is still writing.

    :raises BagInUseError: naming the part being written.
    """
    busy = [p.name for p in part_files(bag) if split_in_use(p)]
    if busy:
        raise BagInUseError(
            f"{bag}: part {', '.join(busy)} is being written by a running process; "
            "try again when it has stopped"
        )


# --------------------------------------------------------------------------
# Ids
# --------------------------------------------------------------------------

def split_ids(index: int) -> range:
    """The schema and channel ids of the recorder's split ``index``."""
    block = index % SPLIT_ID_BLOCKS
    return range(max(1, block * SPLIT_ID_BLOCK), (block + 1) * SPLIT_ID_BLOCK)


def part_block(block: int) -> range:
    """The ids of the parts' block ``block``."""
    first = PART_ID_FIRST + block * PART_ID_BLOCK
    return range(first, first + PART_ID_BLOCK)


def claim_ids(bag: Path, owner: str) -> range:
    """Claim the first free block of ids for the writer of the file ``owner``.

    The claim is the marker ``bag/parts/ids/<block>`` created exclusively, so two
    processes never claim one block. When all are claimed, block 0 is returned
    (its ids may then clash, and the join renumbers).
    """
    folder = parts_folder(bag) / IDS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    for block in range(PART_ID_BLOCKS):
        try:
            descriptor = os.open(folder / f"{block:03d}", os.O_CREAT | os.O_EXCL | os.O_WRONLY,
                                 0o644)
        except FileExistsError:
            continue
        try:
            os.write(descriptor, f"{owner}\n".encode())
        finally:
            os.close(descriptor)
        return part_block(block)
    return part_block(0)
