"""pun-lightning: active view selection with neural uncertainty maps (PUN), on PyTorch Lightning.

The package holds the bottom layer (``geometry``, ``views``, ``formats``, ``metrics``), the rooms
``training`` and ``avs``, and the top layer ``app`` (docs/architecture.md); ``data_gen`` (Blender
rendering and the NUM dataset) and ``callbacks`` are sibling packages. Importing this package never
imports bpy, torch or Lightning: the public API below is loaded on first use.

- ``NextBestView``: next-best-view for your own camera (``pun_lightning.app.next_view``).
"""

__version__ = "0.1.0"
__all__ = ["NextBestView"]


def __getattr__(name: str):
    if name == "NextBestView":  # the façade reaches the top layer lazily (tests/test_layers.py allows it here)
        from pun_lightning.app.next_view import NextBestView

        return NextBestView
    raise AttributeError(f"module 'pun_lightning' has no attribute {name!r}")
