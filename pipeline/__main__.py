"""`python -m pipeline` is the twin of the `fisheye` console script."""

import sys

from pipeline.cli import main

sys.exit(main())
