"""Active view selection: the PUN policy, selectors, environments, scoring and the benchmark.

- ``policy``: the PUN next-best-view step (interpolation, redundancy filters, aggregations), torch.
- ``views``: observations (``Views``) and pre-rendered view banks (format, reader).
- ``environment``: where observations come from (``BankEnvironment``, ``BlenderEnvironment``).
- ``selectors``: methods behind one interface (``pun``, ``pun-oracle``, ``random``, ``uniform``,
  ``farthest``, ``all-eval``).
- ``rollout``: one selection run and its replayable JSON log.
- ``scoring``: coverage (Vis, Vis. A.), the fused-point reconstruction backbone, image and mesh metrics.
- ``export``: a selection as a NeRF / nerfstudio dataset.
- ``evaluate`` / ``cli``: ``python -m pun_lightning select|evaluate``.

Nothing here imports bpy unless a ``BlenderEnvironment`` is made.
"""
