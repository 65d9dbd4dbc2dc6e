"""The paper's figures, reproduced offline on the linear coupled model (section 8.1, Fig. 5).

An analysis tool beside :mod:`benchmarks`, not part of any service: ``tandem reproduce``
runs :mod:`reproduction.figures`.
"""

import common  # noqa: F401  (pins BLAS to one thread: common.threads)
