"""``intentsim bench``'s harness: speed, measured as ratios within one run on one machine.

Each case runs a few times after a warm-up and reports medians, with the ratio
that matters for it (so numbers from different machines compare by their
ratios, and no timing is ever asserted in the test suite). The cases live with
their paper (:mod:`intentsim.diagrams.prosthesis.bench`,
:mod:`intentsim.diagrams.teleop.bench`); ``intentsim bench`` runs both.
``--quick`` shrinks the repetitions, never the cases.
"""

import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence

#: One case of the bench: what it prints while it runs, and the function of ``quick``
#: that measures it (it returns its result keys).
Case = tuple[str, Callable[[bool], dict]]


def median_time(fn, repeats: int, warmup: int = 1) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def machine() -> dict:
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        if names:
            info["cpu_model"] = names[0]
    except OSError:
        pass
    return info


def run_cases(cases: Sequence[Case], quick: bool, progress=print) -> dict:
    """The machine, then every case's keys, in order."""
    results: dict = {"machine": machine(), "quick": quick}
    for label, case in cases:
        progress(f"{label} ...")
        results.update(case(quick))
    return results


def format_table(rows: Sequence[tuple[str, str, str]]) -> str:
    """Rows of (case, median, ratio) under a header, in aligned columns."""
    rows = [("case", "median", "ratio"), *rows]
    width = [max(len(row[i]) for row in rows) for i in range(3)]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, width, strict=True))
                     for row in rows)
