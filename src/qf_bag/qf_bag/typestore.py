"""Message definitions for bags: ROS 2 Jazzy's standard types plus qf_interfaces.

The qf types are registered from the ``.msg`` text (installed share folder or
the source tree), so the recorder embeds full definitions in every bag and a
reader needs no built workspace.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from .errors import BagTypeError

SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / "qf_interfaces" / "msg"


def qf_msg_dir() -> Path:
    """Folder holding qf_interfaces' ``.msg`` files: the install space, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("qf_interfaces")) / "msg"
        if installed.is_dir():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    # a symlinked install resolves into src/qf_bag; the msg files sit beside it
    if SOURCE_MSG_DIR.is_dir():
        return SOURCE_MSG_DIR
    raise BagTypeError("cannot find qf_interfaces/msg: build the workspace or run from the "
                       "source tree")


def qf_typestore(msg_dir: Path | None = None) -> Typestore:
    """A typestore with ROS 2 Jazzy's types and every qf_interfaces message."""
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = msg_dir or qf_msg_dir()
    types = {}
    for path in sorted(folder.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"qf_interfaces/msg/{path.stem}"))
    if not types:
        raise BagTypeError(f"no .msg files in {folder}")
    store.register(types)
    return store
