"""`python -m jaxclunk ARGS`: the `jaxclunk` command line of this copy of the package."""

import sys

from .cli import main

sys.exit(main())
