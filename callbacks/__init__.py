"""Lightning callbacks of pun-lightning.

Installed as a top-level package so that ``class_path: callbacks.UMapPlots`` works from any directory.
"""

from callbacks.avs_rollout import AVSRollout
from callbacks.sample_log import SampleLog
from callbacks.umap_plots import UMapPlots
from callbacks.umap_writer import UMapWriter

__all__ = ["AVSRollout", "SampleLog", "UMapPlots", "UMapWriter"]
