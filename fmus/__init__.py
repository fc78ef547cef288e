"""The FMU side of the project: what is bundled into the FMUs and how their binary is made.

* ``fmi_bridge.py``: the Python half of the FMUs' binaries, FMI 2.0 and 3.0 (bundled into
  every FMU as ``resources/rendezvous_fmi_bridge.py``);
* ``native/``: the C half (``fmi2_python.c``, ``fmi3_python.c``) and what they share;
* :mod:`fmus.binary`: compiles the C half with the machine's C compiler and writes the
  run-time configuration each FMU carries.

Built ``.fmu`` files written into this folder by ``rendezvous build`` are output, not
source.
"""

import sys as _sys

#: The oldest Python the project runs on and builds FMUs with (pyproject.toml's
#: requires-python).  Checked here, before anything else of the project is imported,
#: in a way every Python 3 can read.
MIN_PYTHON = (3, 11)
if _sys.version_info < MIN_PYTHON:
    raise SystemExit("rendezvous-fmi needs Python %d.%d or newer; this is Python %s (%s)"
                     % (MIN_PYTHON + (_sys.version.split()[0], _sys.executable)))
