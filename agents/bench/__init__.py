"""The benchmark: the suite and its seeds (:mod:`.suite`), the one rollout loop
(:mod:`.rollout`), the statistics (:mod:`.stats`), the oracle (:mod:`.oracle`,
:mod:`.headroom`), controller tuning (:mod:`.tuning`), results and plots (:mod:`.results`,
:mod:`.plots`) and the ``lsdiff-bench`` command line (:mod:`.cli`).

Importing this package loads nothing heavy: each module is imported where it is used.
"""
