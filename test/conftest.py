"""Make the project's packages importable from the source tree.

Pure-core tests need no build; graph tests need the built ``qf_interfaces`` as
well, which ``make test`` puts on the path through ``tools/qf_env.sh``.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the command-line tools' helpers (qf_tools) are imported by tests too
if str(ROOT / "tools") not in sys.path:
    sys.path.insert(0, str(ROOT / "tools"))
for package in sorted((ROOT / "src").iterdir()):
    if (package / "setup.py").exists() and str(package) not in sys.path:
        sys.path.insert(0, str(package))
