"""Active view selection: the PUN policy, selectors, environments, rollouts and scoring.

- ``policy``: the PUN next-best-view step (interpolation, redundancy filters, aggregations), torch.
- ``environment``: where observations come from (the ``Environment`` protocol, ``BankEnvironment``).
- ``selectors``: methods behind one interface (``pun``, ``pun-oracle``, ``random``, ``uniform``,
  ``farthest``, ``all-eval``).
- ``rollout``: one selection run and its replayable JSON log.
- ``scoring``: coverage (Vis, Vis. A.), the fused-point reconstruction backbone, image and mesh metrics.
- ``radiance_field``: the backbone trained from scratch on the chosen views (voxel grids, pure torch).
- ``nerf_selectors``: the baselines that retrain it after every view (``wd``, ``activenerf``).
- ``export``: a selection as a NeRF / nerfstudio dataset.

Selection imports only the bottom layer (``geometry``, ``metrics``, ``seeding``, ``views``,
``formats``): never ``data_gen`` or training. What joins them (the Blender environment, UPNet
checkpoints, the oracle's labels, ``select`` / ``evaluate``) is in ``pun_lightning.app``.
"""
