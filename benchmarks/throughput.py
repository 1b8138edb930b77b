"""Throughput of the bipedenv envs against raw MuJoCo and Gymnasium's Walker2d-v5.

The same as ``bipedenv bench-speed`` (:mod:`bipedenv.throughput`, installed with the package):

    python benchmarks/throughput.py [--seconds 5] [--rounds 5] [--json] [--skip-vector]
"""

from __future__ import annotations

import sys

from bipedenv.throughput import main

if __name__ == "__main__":
    sys.exit(main())
