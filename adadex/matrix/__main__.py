"""python -m adadex.matrix (make matrix)."""

import sys

from adadex.matrix.cli import main

sys.exit(main())
