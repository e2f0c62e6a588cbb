"""`python -m trijax ...`: the command line (`trijax._app._cli`)."""

import time

STARTED = time.perf_counter()  # before the imports: the phase lines count the import too

import sys  # noqa: E402

from ._app._cli import main  # noqa: E402

sys.exit(main())
