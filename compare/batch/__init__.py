"""Batch runs: every scene × sweep point rendered, measured, cached and reported.

``lightgap run [FILES...]`` (wired by :mod:`compare.cli` to :func:`add_arguments`
and :func:`run_command`) renders each scene file (default: every scene in
``scenes/``) at each point of its sweep through :func:`compare.pipeline.render_scene`
and writes, under ``--out`` (default ``reports/latest``)::

    DIR/SCENE/SCENE.exr            every layer (multi-layer OpenEXR, see compare.exr)
    DIR/SCENE/SCENE.json           its metrics, per-object table, metadata, cache key
    DIR/SCENE/SCENE@LABEL.exr      … one pair per sweep point
    DIR/SCENE/index.html           the scene's page (viewer, charts), data in DIR/SCENE/data/
    DIR/metrics.json, metrics.csv  every metric of every scene
    DIR/index.html                 the sortable table of scenes
    DIR/batch.json                 the manifest: cache keys, what each run rendered, timings

Only one run may write a folder at a time (a lock file, ``DIR/.lightgap.lock``).

Caching
    Each result is stored with a key: a hash of the scene at that point
    (``scene.digest``: its TOML content and its mesh files), the render
    options, the sweep label, the Mitsuba variant, the backend, the package
    version and the code that renders and measures (:func:`code_fingerprint`:
    the package's sources other than the batch runner, the command line and
    the report, plus the Mitsuba and Dr.Jit versions). A result whose
    ``.json`` holds the same key (and whose ``.exr`` exists) is not rendered
    again; a change to a renderer or a metric renders everything again.

Interruption
    Every file is written to a temporary name in its directory, fsynced and
    renamed (:func:`compare.atomic.atomic_file`; the report's thumbnails and
    viewer data, rebuilt from the results when missing, are renamed without
    the fsync); the ``.exr`` of a point is
    written before its ``.json``, so a point is finished exactly when its
    ``.json`` names its key. Ctrl-C (SIGINT) or SIGTERM stops after the files
    of the finished points (and the report of those) are written; a killed
    run leaves at most a hidden temporary file, removed by the next run,
    which resumes where the last one stopped.

Sweeps
    A scene file may declare one sweep (validated by :mod:`compare.scene`)::

        [sweep]
        key = "materials.shiny.exponent"   # any key path
        values = [1, 4, 16, 64, 256]       # any TOML values
        labels = ["n=1", "n=4", "n=16", "n=64", "n=256"]   # optional, distinct

    ``--sweep KEY=V1,V2,...`` (repeatable: the points are the Cartesian
    product) replaces the files' own sweeps; values are TOML valu

Clusters
    ``--scheduler tcp://HOST:8786`` (or ``local:N``) renders the points that
    are not cached on a Dask cluster (:mod:`compare.batch.cluster`, the
    protocol in :mod:`compare.batch.remote`); the workers hand each point's
    files back (or, with ``--shared-fs``, leave them in ``DIR/.lightgap-staging``)
    and only this process puts them in place, atomically, as above.

Rooms
    ==============  ========================================================
    module          job
    ==============  ========================================================
    ``sweeps``      the ``--sweep`` syntax: key paths and TOML values
    ``planning``    entries (scene × sweep point), output stems, cache keys
    ``store``       the output folder on disk: results, their hashes, the
                    manifest, the marker and the temporaries
    ``outcomes``    what happened to each entry, and the batch's summary
    ``workers``     supervised worker processes (one crash fails one task)
    ``points``      one way to render a point (its scene, the pipeline, its key)
    ``cluster``     ``--scheduler``: the points on a Dask cluster, the client's side
    ``remote``      what runs on a Dask worker: its checks, one point's task
    ``run``         the run itself: plan, render in the workers, report
    ``tables``      the rows of the index and ``metrics.json`` / ``.csv``
    ``command``     ``lightgap run``'s arguments, log lines and exit codes
    ==============  ========================================================
"""

from ..rows import FINISHED, Row, Status
from .command import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, add_arguments, main, run_command
from .outcomes import BatchError, BatchSummary, ClusterError, Outcome, OutputError
from .planning import (
                   CACHE_FORMAT,
                   DEFAULT_SCENES,
                   Entry,
                   cache_key,
                   code_fingerprint,
                   expand_files,
                   plan,
                   point_scene,
                   safe_stem,
)
from .run import run_batch
from .store import (
                   DEFAULT_OUT,
                   MANIFEST,
                   MARKER,
                   entry_paths,
                   file_digest,
                   is_cached,
                   kept_entries,
                   prepare_output,
                   read_manifest,
                   read_result,
                   write_result,
)
from .sweeps import SweepSpec, check_sweep_product, parse_sweep
from .tables import build_rows, write_tables

__all__ = [
    "BatchError", "BatchSummary", "CACHE_FORMAT", "ClusterError", "DEFAULT_OUT", "DEFAULT_SCENES", "EXIT_FAILED",
    "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "Entry", "FINISHED", "MANIFEST", "MARKER", "Outcome",
    "OutputError", "Row", "Status", "SweepSpec", "add_arguments", "build_rows", "cache_key",
    "check_sweep_product", "code_fingerprint", "entry_paths", "expand_files", "file_digest",
    "is_cached", "kept_entries", "main", "parse_sweep", "plan", "point_scene", "prepare_output", "read_manifest",
    "read_result", "run_batch", "run_command", "safe_stem", "write_result", "write_tables",
]
