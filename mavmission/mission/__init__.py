"""From a path in local metres to MAVLink mission items for one autopilot.

:mod:`~mavmission.mission.items` holds the items and the :class:`Mission` every later stage
sees; :mod:`~mavmission.mission.build` makes them, :mod:`~mavmission.world.geodesy` converts
local east/north/up metres to WGS84 through pymap3d. No files, no sockets.
"""
