"""``python -m manreg_core``: the ``manreg`` command line."""

import sys

from .cli import main

sys.exit(main())
