"""Lightning callbacks of pun-lightning (UMap plots, active-view-selection rollouts).

Installed as a top-level package so that ``class_path: callbacks.X`` works from any directory.
"""
