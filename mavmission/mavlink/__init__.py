"""MAVLink: the mission protocol as sans-IO state machines, the transport that drives them,
and the fake autopilot that mirrors the real ones.

:mod:`~mavmission.mavlink.protocol` (ground station) and :mod:`~mavmission.mavlink.vehicle`
(autopilot) import no sockets; :mod:`~mavmission.mavlink.connection` and
:mod:`~mavmission.mavlink.fake` put them on the wire.
"""
