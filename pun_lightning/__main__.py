"""``python -m pun_lightning``: see ``pun_lightning.cli``."""

from pun_lightning.cli import main

if __name__ == "__main__":
    main()
