"""`python -m trijax ...`: the command line (`trijax._app._cli`)."""

import sys

from ._app._cli import main

sys.exit(main())
