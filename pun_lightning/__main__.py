"""``python -m pun_lightning``: ``fit|validate|test|predict`` (``pun_lightning.cli``, LightningCLI) and
``select|evaluate`` (active view selection, ``pun_lightning.avs.cli``)."""

import sys

AVS_COMMANDS = ("select", "evaluate")

if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in AVS_COMMANDS:
        from pun_lightning.avs.cli import main as avs_main

        sys.exit(avs_main(sys.argv[1:]))
    from pun_lightning.cli import main

    main()
