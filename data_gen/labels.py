"""UMap labels (PROTOCOL §2): synthesise the object from one view, score it against the truth at the anchors.

The one function behind the NUM dataset's targets (``data_gen.generate``) and the ``pun-oracle``
selector's maps (wired in ``pun_lightning.app``): both give it the view and the ground-truth views
at that view's anchors, and get the raw metric values back.
"""

from __future__ import annotations

import numpy as np
import torch

from data_gen.synthesize import DepthSplatSynthesizer, Synthesizer
from pun_lightning.metrics import ImageMetrics
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views


class UMapLabeler:
    """UMaps of single views: ``labeler(view, truth) -> {metric: (K,) tensor}`` in raw units.

    Args:
        synthesizer: single-view synthesis (``data_gen.synthesize``; default ``DepthSplatSynthesizer``).
        metrics: the image metrics (default PSNR, SSIM, MSE; LPIPS with local weights).
        stopwatch: where the ``synthesis`` and ``metrics`` seconds are added (a private one by default).
    """

    def __init__(self, synthesizer: Synthesizer | None = None, metrics: ImageMetrics | None = None,
                 stopwatch: Stopwatch | None = None):  # fmt: skip
        self.synthesizer = synthesizer or DepthSplatSynthesizer()
        self.metrics = metrics or ImageMetrics()
        self.stopwatch = stopwatch or Stopwatch("synthesis", "metrics")

    @property
    def available(self) -> tuple[str, ...]:
        """The metrics a UMap gets (LPIPS only with weights)."""
        return tuple(self.metrics.available)

    def __call__(self, view: Views, truth: Views) -> dict[str, torch.Tensor]:
        """``view``: one view; ``truth``: the K views at its anchors, entry k = anchor k."""
        with self.stopwatch("synthesis"):
            synthesized = self.synthesizer(view, truth.c2w)
        with self.stopwatch("metrics"):
            return self.metrics(torch.from_numpy(np.ascontiguousarray(synthesized)), torch.from_numpy(truth.on_white))
