"""The top layer: the commands and the wiring between data generation, training and selection.

- ``cli``: ``python -m pun_lightning`` (dispatches to ``train`` and ``avs_cli``).
- ``train``: ``fit|validate|test|predict`` (LightningCLI), with the DataModule that generates its
  dataset on a fresh clone (``data_gen``).
- ``avs_cli``: ``select`` (one object) and ``evaluate`` (``evaluate``: the benchmark and its reports).
- ``environments``: ``BlenderEnvironment``, selection's environment rendered by ``data_gen``.
- ``sources``: UMaps for selection from a UPNet checkpoint, and the oracle's from the NUM labels.

Only this package and ``callbacks`` may import both ``data_gen`` and ``pun_lightning.training`` /
``pun_lightning.avs`` (tests/test_layers.py); see docs/architecture.md.
"""
