"""``python -m pinhop``: the same as the ``pinhop`` command."""

import sys

from pinhop.cli import main

sys.exit(main())
