#!/usr/bin/env python3
"""Derive mitrack body files from a Yeadon (1990) 95-measurement file (:mod:`mitrack.body.derive`).

Usage::

    python tools/derive_body.py mitrack/scenes/bodies/measurements/reference-male.toml \
        --out mitrack/scenes/bodies/reference-male.toml [--ellipsoids volume|outline]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from mitrack.body.derive import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
