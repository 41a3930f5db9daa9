"""Dataset generation with Blender: objects, rendering, UMap labels, and the NUM dataset's shards.

Only ``render`` imports ``bpy``; the geometry and formats it follows are ``pun_lightning``'s bottom
layer (``geometry``, ``views``, ``formats``). Importing this package changes no process state.
"""
