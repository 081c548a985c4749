#!/usr/bin/env python
"""The oracle's headroom table: ``python benchmarks/headroom.py --help``.

A thin command line over :mod:`agents.bench.headroom`, where the method and the JSON it
writes are documented.
"""

import sys

from agents.bench.headroom import main

if __name__ == "__main__":
    sys.exit(main())
