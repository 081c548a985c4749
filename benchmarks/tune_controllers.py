#!/usr/bin/env python
"""Tune the rule-based controllers on the tuning seeds: ``python benchmarks/tune_controllers.py
--help``.

A thin command line over :mod:`agents.bench.tuning`, where the searches and the files they
write are documented.
"""

import sys

from agents.bench.tuning import main

if __name__ == "__main__":
    sys.exit(main())
