"""Throughput across all workers: items done, items per second and the time left, for the progress bar."""

from __future__ import annotations

import time


class Throughput:
    def __init__(self, total: int):
        self.total = total
        self.done = 0
        self.start = time.perf_counter()

    def advance(self, n: int = 1) -> dict:
        """Count ``n`` more items done; return the fields the progress bar prints (``per_s``, ``left_s``)."""
        self.done += n
        elapsed = time.perf_counter() - self.start
        per_s = self.done / elapsed if elapsed > 0 else 0.0
        fields = {"per_s": per_s}
        if per_s > 0:
            fields["left_s"] = (self.total - self.done) / per_s
        return fields
