"""The ``mavmission`` command line: the only part of the package that prints.

Each command imports what its options need when they need it, so that ``validate`` does not
pay for pymavlink, nor ``plan`` for matplotlib without ``--plot``.
"""

from mavmission.cli.commands import build_parser, main

__all__ = ["build_parser", "main"]
