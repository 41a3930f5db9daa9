"""``python -m data_gen``: see ``data_gen.cli``."""

from data_gen.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
