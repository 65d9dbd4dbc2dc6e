"""Shared by every tandem process: messages, keys, bus, runtime, config, model, leaves.

Importing it first pins BLAS to one thread (:mod:`common.threads`), before NumPy loads.
"""

from common import threads

threads.pin()
