"""The benchmarks (importing common first pins BLAS to one thread, common.threads)."""

import common  # noqa: F401
