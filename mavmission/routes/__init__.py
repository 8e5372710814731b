"""Existing missions against obstacles: check every leg, and reroute the legs that cross.

On top of ``mission`` (the items) and ``planning`` (the planner and the independent
checker): ``legs.py`` turns items into legs in local metres, ``check.py`` checks them,
``reroute.py`` inserts detour waypoints, ``obstacles.py`` reads what they are checked against.
"""
