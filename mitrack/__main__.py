"""``python -m mitrack``: the command line (:mod:`mitrack.cli`)."""

import sys

from .cli import main

sys.exit(main())
