"""Active view selection: the PUN policy, selectors, environments, rollouts and scoring.

- ``methods``: the method registry (every selection method by name, with its traits) and ``make_selector``.
- ``backbones``: the backbone registry (every reconstruction, with its settings key and table note).
- ``policy``: the PUN next-best-view step (interpolation, redundancy filters, aggregations), torch.
- ``selectors``: the selectors behind one interface (PUN and its oracle, random, uniform, farthest,
  the fixed sets).
- ``plans``: the reference code's baselines as its code runs them, and the budget-told lattice.
- ``retraining``: the baselines that retrain a radiance field after every view (WD, ActiveNeRF, NVF).
- ``environment``: where observations come from (the ``Environment`` protocol, ``BankEnvironment``).
- ``rollout``: one selection run and its replayable JSON log; ``select_and_score``.
- ``capture_session``: one selector driven step by step from outside (``CaptureSession``, your own captures).
- ``scoring``: the ``Scorer``: coverage (Vis, Vis. A.), image and mesh metrics of a backbone's renders.
- ``fused_points``: the fused-point backbone (the chosen views' RGB-D splatted).
- ``radiance_field``: the radiance field trained from scratch on the chosen views (a package by role).
- ``nerfstudio``: scoring with an external nerfstudio (``ns-train``, ``ns-eval``).
- ``statistics``: means over objects and seeds, paired wins and differences with bootstrap intervals.
- ``export``: a selection as a NeRF / nerfstudio dataset.

Selection imports only the bottom layer (``geometry``, ``metrics``, ``seeding``, ``views``,
``formats``): never ``data_gen`` or training. What joins them (the Blender environment, UPNet
checkpoints, the oracle's labels, ``select`` / ``evaluate``) is in ``pun_lightning.app``.
"""
