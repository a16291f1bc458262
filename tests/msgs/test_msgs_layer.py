"""``carma.msgs`` sits beside ``carma.core`` at the bottom: it imports nothing else from carma
(docs/ARCHITECTURE.md, "Imports point downwards only"), yet its errors share carma's root."""

from __future__ import annotations

import subprocess
import sys


def test_msgs_does_not_import_core() -> None:
    code = ("import importlib, pkgutil, sys, carma.msgs\n"
            "for m in pkgutil.iter_modules(carma.msgs.__path__):\n"
            "    importlib.import_module('carma.msgs.' + m.name)\n"
            "from carma.msgs import carma_msgs\n"
            "carma_msgs.DriverStatus\n"
            "print(sorted(m for m in sys.modules if m.startswith('carma.') and not m.startswith('carma.msgs')"
            " and m != 'carma.errors'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_message_errors_share_the_root_error_of_core() -> None:
    from carma.core.errors import CarmaError as CoreCarmaError
    from carma.errors import CarmaError
    from carma.msgs import MessageError
    from carma.msgs.cdr import CdrError

    assert CoreCarmaError is CarmaError
    assert issubclass(MessageError, CarmaError) and issubclass(CdrError, CarmaError)
