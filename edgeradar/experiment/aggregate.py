"""Cells across seeds: a row's mean and spread, and which differences between methods exceed the spread.

- ENS per seed: that seed's accuracy terms (BEV AP normal, BEV AP adverse, NDS) with the row's
  parameters and MACs (:func:`edgeradar.profile.screening.score`, NetScore's units);
- FPS, parameters and MACs come from the row's measuring cell (one bundle per row), so their
  spread is ``None``;
- mean: the arithmetic mean over seeds; ``None`` when any seed's value is undefined (an AP of 0
  leaves ENS undefined: log10 has no value), so that a mean never hides a missing seed;
- spread: the sample standard deviation over seeds (``ddof=1``); ``None`` with one seed;
- a difference between two methods of one detector *exceeds the spread* when
  ``|mean_a - mean_b| > spread_a + spread_b``; with one seed it is unknown (``None``).
  Differences that do not exceed it are noise at this number of seeds.
"""

from __future__ import annotations

import json
import math
from typing import Iterable, Sequence

from ..profile.screening import score
from .cells import ACCURACY, METRICS, SEED_INDEPENDENT

COMPARED = ("bev_ap", "ap_3d", "ap_adverse", "nds", "fps", "ens")  # higher is better; params, MACs: per model


def mean(values: Sequence[float | None]) -> float | None:
    if not values or any(v is None for v in values):
        return None
    return float(sum(values) / len(values))


def spread(values: Sequence[float | None]) -> float | None:
    """Sample standard deviation (ddof=1); None with fewer than two values or any undefined."""
    if len(values) < 2 or any(v is None for v in values):
        return None
    m = sum(values) / len(values)
    return float(math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1)))


def exceeds(mean_a, spread_a, mean_b, spread_b) -> bool | None:
    """Whether ``|mean_a - mean_b| > spread_a + spread_b``; None when any of them is undefined."""
    if None in (mean_a, spread_a, mean_b, spread_b):
        return None
    return abs(mean_a - mean_b) > spread_a + spread_b


def _seed_ens(cell: dict, params, macs) -> tuple[float | None, str | None]:
    if params is None or macs is None:
        return None, "no measured bundle for this row (parameters and MACs unknown)"
    accuracy = {"by_weather": {"normal": {"bev_ap": cell["ap_normal"]}} if cell["ap_normal"] is not None else {},
                "adverse": {"bev_ap": cell["ap_adverse"]} if cell["ap_adverse"] is not None else None,
                "nds": cell["nds"]}
    value, _, reason = score(accuracy, params, macs)
    return value, reason


def aggregate_rows(cells: Iterable[dict], order: Sequence[tuple[str, str]]) -> list[dict]:
    """One row per (model, preprocessing) in ``order``: means, spreads, per-seed values, differences."""
    by_row: dict[tuple[str, str], list[dict]] = {}
    for c in cells:
        by_row.setdefault((c["model"], c["preprocess"]), []).append(c)
    rows = []
    for key in order:
        group = sorted(by_row.get(key, []), key=lambda c: c["seed"])
        if not group:
            continue
        measured = [c for c in group if c["measured"]]
        row = {"model": key[0], "preprocess": key[1]}
        row.update({m: mean([c[m] for c in measured]) for m in METRICS if m in SEED_INDEPENDENT})
        per_seed = []
        for c in group:
            ens_value, reason = _seed_ens(c, row["params"], row["macs"])
            per_seed.append({"seed": c["seed"], **{m: c[m] for m in ACCURACY},
                             "ens": ens_value, "ens_reason": reason, "ap_normal": c["ap_normal"],
                             "measured": c["measured"], "cached": c.get("cached", False), "seconds": c.get("seconds")})
        row.update({m: mean([s[m] for s in per_seed]) for m in METRICS if m not in SEED_INDEPENDENT})
        row["spread"] = {m: spread([s[m] for s in per_seed]) if m not in SEED_INDEPENDENT else None for m in METRICS}
        row["per_seed"] = per_seed
        row["seeds"] = [c["seed"] for c in group]
        row["fps_basis"] = measured[0]["fps_basis"] if measured else None
        row["macs_frame"] = measured[0]["macs_frame"] if measured else None
        row["timed_with"] = measured[0].get("timed_with") if measured else None
        rows.append(row)
    for row in rows:
        row["differences"] = _differences(row, [r for r in rows if r["model"] == row["model"] and r is not row])
    return rows


def fps_machines_note(rows: Sequence[dict]) -> str | None:
    """A line for the result where the rows' FPS were timed with more than one ``timed_with`` (machines or
    nodes of a cluster, or runtimes), else None."""
    timed_with = {json.dumps(r["timed_with"], sort_keys=True) for r in rows if r.get("timed_with")}
    if len(timed_with) < 2:
        return None
    return (f"the rows' FPS were timed on {len(timed_with)} machines or runtimes (each row's timed_with says "
            f"which): compare FPS between rows timed alike")


def _differences(row: dict, others: list[dict]) -> dict:
    """``{other_method: {metric: {"difference": this - other, "exceeds_spread": bool | None}}}``."""
    out = {}
    for other in others:
        out[other["preprocess"]] = {
            m: {"difference": None if row[m] is None or other[m] is None else row[m] - other[m],
                "exceeds_spread": exceeds(row[m], row["spread"][m], other[m], other["spread"][m])}
            for m in COMPARED}
    return out


def best_in_group(rows: list[dict], model: str, metric: str) -> tuple[str | None, bool | None]:
    """The method with the best mean ``metric`` for ``model``, and whether its lead over every other
    method exceeds the spread (None: unknown, one seed or an undefined value)."""
    group = [r for r in rows if r["model"] == model and r[metric] is not None]
    if not group:
        return None, None
    best = max(group, key=lambda r: r[metric])
    if sum(r[metric] == best[metric] for r in group) > 1:
        return None, None  # a tie has no best
    verdicts = [best["differences"][r["preprocess"]][metric]["exceeds_spread"] for r in group if r is not best]
    if not verdicts or None in verdicts:
        return best["preprocess"], None
    return best["preprocess"], all(verdicts)
