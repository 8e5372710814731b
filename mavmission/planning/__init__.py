"""From a :class:`~mavmission.planning.problem.Problem` to a checked path.

:mod:`~mavmission.planning.dispatch` is the one entry point for every algorithm, and
:mod:`~mavmission.planning.geometry` the independent checker that every path passes. Imports
the map (to build a Problem from it) and nothing of missions, files or MAVLink.
"""
