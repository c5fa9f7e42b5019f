"""``python -m fuzzytrack``: the ``fuzzytrack`` command line."""

import sys

from fuzzytrack.cli import main

sys.exit(main())
