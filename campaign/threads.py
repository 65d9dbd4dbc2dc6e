"""One BLAS thread in every process that runs trials: the campaign's determinism needs it.

OpenBLAS splits a product across its threads differently for different thread counts, and
the composition's floats then differ in the last bits (measured: goal errors differing at
1e-14 between a 2-thread and a 1-thread process), so a trial's row would depend on where it
ran. The count is fixed by the environment before NumPy loads BLAS: :func:`pin` runs when
``campaign`` is imported, and the engines give the same environment to their workers.
"""

from __future__ import annotations

import os
import sys

SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Also W workers on W cores, not W × cores threads."""

in_effect = False
"""Whether this process's BLAS runs one thread (pinned before NumPy was imported, or the
environment already said so)."""


def pin() -> None:
    """Set :data:`SINGLE_THREADED` in this process's environment (for its children too)."""
    global in_effect
    already = all(os.environ.get(k) == v for k, v in SINGLE_THREADED.items())
    in_effect = already or "numpy" not in sys.modules
    os.environ.update(SINGLE_THREADED)
