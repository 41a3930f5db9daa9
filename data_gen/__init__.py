"""Dataset generation with Blender: objects, rendering, and the NUM dataset (uncertainty maps).

Only the rendering modules import ``bpy``; the geometry they follow is ``pun_lightning.geometry``.
"""
