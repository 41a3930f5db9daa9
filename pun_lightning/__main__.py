"""``python -m pun_lightning``: see ``pun_lightning.app.cli``."""

import sys

from pun_lightning.app.cli import main

if __name__ == "__main__":
    sys.exit(main())
