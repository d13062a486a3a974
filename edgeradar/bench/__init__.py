"""Benchmarks: commands that measure, never tests that assert time (``edgeradar bench ...``).

Each benchmark runs its contenders side by side in one process, repeats each,
reports the median in milliseconds and ratios, and returns a JSON-ready dict
that records the machine it ran on.
"""

from .common import machine_info, time_ms
