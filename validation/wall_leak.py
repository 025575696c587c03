"""Leakage through a wall, plain walls (Fig. 2) against the dense face of Fig. 3.

    python validation/wall_leak.py [--dim 3] [--speeds 20 50 100] [--out validation/output/wall-leak]

The comparison itself is :mod:`snowmps.validate.wall_leak` (tests/test_dense_walls.py uses
the same impact runs).
"""

import sys

from snowmps.validate.wall_leak import main

if __name__ == "__main__":
    sys.exit(main())
