"""The world the vehicle flies in: the map file, its validation and its obstacle kinds.

Imports nothing of planning, missions, files or MAVLink: a map is plain data.
"""

#: Obstacle files that ``world.imports`` reads, by suffix. Here, not there, so that a command
#: can tell an obstacle file from a map without loading the importers.
IMPORT_SUFFIXES = {".geojson": "geojson", ".json": "geojson", ".kml": "kml", ".plan": "plan"}
