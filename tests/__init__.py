"""The test suite (importing common first pins BLAS to one thread, common.threads)."""

import common  # noqa: F401
