"""``tandem campaign``: how often the pair survives rooms, loads and mishaps drawn at random.

A campaign spec (TOML, under ``campaigns/``, schema :mod:`campaign.spec`) is a distribution
of trials. Each trial is a pure function of (spec, campaign seed, trial seed)
(:mod:`campaign.trial`): a sampled scenario (:mod:`campaign.sample`) run on the in-process
composition (:class:`common.loop.Composition`), scored from the truth
(:mod:`campaign.outcome`). The engines (:mod:`campaign.engines`) run trials in worker
processes or as Ray tasks; :mod:`campaign.report` writes the table, the summary and the plots.
"""

import common  # noqa: F401  (pins BLAS to one thread before NumPy loads: common.threads)
