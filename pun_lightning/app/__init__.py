"""The top layer: the commands and the wiring between data generation, training and selection.

- ``cli``: ``python -m pun_lightning`` (dispatches to ``train`` and ``avs_cli``).
- ``train``: ``fit|validate|test|predict`` (LightningCLI), with the DataModule that generates its
  dataset on a fresh clone (``data_gen``).
- ``avs_cli``: ``select`` (one object) and ``evaluate`` (``evaluate``: the benchmark and its reports).
- ``blender_environment``: ``BlenderEnvironment``, selection's environment rendered by ``data_gen``.
- ``parts``: a selection's parts (``selection_parts``): UMaps from a UPNet checkpoint, the oracle's
  from the NUM labels, the scale a mesh is rendered at.
- ``next_view``: ``NextBestView`` and ``next-view``, next-best-view for a user's own camera.
- ``evaluate``: the benchmark, a package by role; ``reports``: its tables and figures.
- ``resume``: ``fit --ckpt_path last``; ``sweep``: ablation grids on local or Slurm executors.

Only this package and ``callbacks`` may import both ``data_gen`` and ``pun_lightning.training`` /
``pun_lightning.avs`` (tests/test_layers.py); see docs/architecture.md.
"""
