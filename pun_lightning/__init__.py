"""pun-lightning: active view selection with neural uncertainty maps (PUN), on PyTorch Lightning.

Layout: ``geometry`` (the one home of viewpoint conventions), ``cli`` (``python -m pun_lightning``).
The data module, UPNet and the selection policy arrive with their issues; ``data_gen`` (Blender
rendering and the NUM dataset) and ``callbacks`` are sibling packages. Importing this package never
imports bpy.
"""

__version__ = "0.1.0"
