"""A script's main: a :class:`~qf_client.Fleet` for its body, and its exit code.

::

    def fly(fleet: Fleet) -> None:
        fleet.formation(1).takeoff(30).wait(timeout=120)

    if __name__ == "__main__":
        sys.exit(run_script(fly))

``run_mission.py --script`` makes that exit code the run's.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ClientError
from .fleet import Fleet

FAILED = 1
"""Exit code of a script whose request did not happen (the error said on stderr)."""
INTERRUPTED = 130
"""Exit code of a script stopped by Ctrl-C (or by ``run_mission`` ending first)."""


def run_script(body: Callable[[Fleet], object], **fleet_options: Any) -> int:
    """Run ``body(fleet)`` with a fleet of the run (closed after it); its exit code.

    :param fleet_options: for :class:`~qf_client.Fleet` (``formations``, ``timeout``, ...).
    :return: 0 when ``body`` returned; :data:`FAILED` when a :class:`ClientError` or a
        ``ValueError`` (a bad argument) ended it, said on stderr in one line;
        :data:`INTERRUPTED` on Ctrl-C.
    """
    name = Path(sys.argv[0]).stem or "qf_client"
    try:
        with Fleet(**fleet_options) as fleet:
            body(fleet)
    except (ClientError, ValueError) as error:
        print(f"{name}: {error}", file=sys.stderr, flush=True)
        return FAILED
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr, flush=True)
        return INTERRUPTED
    return 0
