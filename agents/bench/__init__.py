"""The benchmark: the suite, its version and its seeds (:mod:`.suite`), controller specs
(:mod:`.specs`), the one rollout loop (:mod:`.rollout`), a run with its checks
(:mod:`.evaluate`, on this machine or a Ray cluster: :mod:`.executors`), the statistics
(:mod:`.stats`), results, their provenance and their schema (:mod:`.results`,
:mod:`.provenance`, ``results.schema.json``), the leaderboard (:mod:`.leaderboard`), the
oracle and its headroom table (:mod:`.oracle`, :mod:`.headroom`, :mod:`.oracle_file`),
controller tuning (:mod:`.tuning`), the plots (:mod:`.plots`) and the ``lsdiff-bench``
command line (:mod:`.cli`).

Importing this package loads nothing heavy: each module is imported where it is used.
"""
