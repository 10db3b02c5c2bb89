"""The machine a benchmark ran on, printed at the top of every table."""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time

import numpy as np


def describe() -> str:
    """Platform, CPU model and count, Python and numpy versions, one line each."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return "\n".join(
        [
            f"platform : {platform.platform()}",
            f"cpu      : {cpu} ({os.cpu_count()} logical CPUs)",
            f"python   : {sys.version.split()[0]}   numpy {np.__version__}",
        ]
    )


def host_speed_us() -> float:
    """Median time of ``sum(range(1000))`` [us]: how fast this (shared) host runs right now."""
    times = []
    for _ in range(200):
        t = time.perf_counter()
        sum(range(1000))
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e6
