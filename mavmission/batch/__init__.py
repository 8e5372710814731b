"""Batch planning for fleets: many maps through the main job on a Dask cluster.

The stage on top of :mod:`mavmission.pipeline`: :mod:`~mavmission.batch.engine` sends map
texts to Dask workers, each runs the same :func:`~mavmission.pipeline.run_job` that
``mavmission plan`` runs and sends the files back as data; :mod:`~mavmission.batch.output`
writes them (atomically), decides what ``--resume`` may skip and writes the summary.
``distributed`` is imported only when a batch runs, so nothing else pays for it.
"""

from __future__ import annotations
