"""Hardware driver tests share the driver contract suite one directory up."""

import sys
from pathlib import Path

_DRIVERS_TESTS = str(Path(__file__).resolve().parent.parent)
if _DRIVERS_TESTS not in sys.path:
    sys.path.insert(0, _DRIVERS_TESTS)
