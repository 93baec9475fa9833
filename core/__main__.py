"""``python -m core`` runs the ``explore`` command line (same as the console script)."""

import sys

from core.cli import main

sys.exit(main())
