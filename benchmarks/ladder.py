"""The ladder of an ``lsdiff-bench`` run: every controller against the state machine and
its share of the oracle's headroom, over the suite and the five heavy ids
(:mod:`agents.bench.ladder`).

::

    python benchmarks/ladder.py results/leaderboard/ladder.json.gz \\
        results/leaderboard/ladder_distilled.json.gz \\
        --oracle benchmarks/results/headroom_suite.json
"""

from agents.bench.ladder import main

if __name__ == "__main__":
    raise SystemExit(main())
