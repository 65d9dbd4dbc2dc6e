"""One BLAS thread in every tandem process: determinism across processes needs it.

OpenBLAS splits a product across its threads differently for different thread counts (and
runs a call single-threaded while another thread is inside BLAS), so the controllers'
floats would differ in the last bits between processes: the MPC service against the
in-process composition, a campaign's worker against the parent. The count is fixed by the
environment before NumPy loads BLAS: importing :mod:`common` runs :func:`pin`, every
package of the project imports :mod:`common` first, and child processes inherit the
environment. It also keeps seven processes on two cores from running 7 × 2 BLAS threads.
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
    """Set :data:`SINGLE_THREADED` in this process's environment (for its children too);
    :data:`in_effect` says whether it came in time for this process's NumPy."""
    global in_effect
    already = all(os.environ.get(k) == v for k, v in SINGLE_THREADED.items())
    in_effect = already or "numpy" not in sys.modules
    os.environ.update(SINGLE_THREADED)
