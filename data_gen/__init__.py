"""Dataset generation with Blender: objects, rendering, and the NUM dataset (uncertainty maps).

Only the rendering modules import ``bpy``; the geometry they follow is ``pun_lightning.geometry``.
"""

import os as _os

# Generation interleaves Blender renders with torch ops (synthesis, metrics). torch's OpenMP threads
# spin-wait after each op by default and steal the cores Cycles renders on (3× slower quickstart
# generation, measured). Passive waiting must be chosen before torch loads; an explicit user setting wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
