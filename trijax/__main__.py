"""`python -m trijax ...`: the command line (`trijax._app._cli`)."""

from ._app._cli import run

run()
