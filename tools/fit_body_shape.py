"""Fit the tracking body's ellipsoids to a tracked run's images (experimental).

The same as ``python -m mitrack.experimental.fit_body_shape``; see that module for the options.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from mitrack.experimental.fit_body_shape import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
