"""``python -m mavmission`` runs the command-line interface."""

from mavmission.cli import main

raise SystemExit(main())
