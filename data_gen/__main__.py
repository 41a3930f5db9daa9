"""``python -m data_gen``: see ``data_gen.cli``."""

import os
import sys

# Generation interleaves Blender renders with torch ops (synthesis, metrics). torch's OpenMP threads
# spin-wait after each op by default and steal the cores Cycles renders on (3× slower quickstart
# generation, measured). Passive waiting must be chosen before torch loads, so it is set here, where
# the command starts, and for spawned workers in ``data_gen.generate``; an explicit setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from data_gen.cli import main

if __name__ == "__main__":
    sys.exit(main())
