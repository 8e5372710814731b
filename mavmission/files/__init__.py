"""Mission files in and out: QGroundControl ``.plan``, ``QGC WPL 110``, GeoJSON, and plots.

Text in, text out, written atomically. No sockets and no planner.
"""
