"""The world the vehicle flies in: the map file, its validation and its obstacle kinds.

Imports nothing of planning, missions, files or MAVLink: a map is plain data.
"""
