"""The paper's side of the comparison: its printed names, its numbers, its claims, checked on a result.

The numbers are the paper's Tables "Results of tensor preprocessing" and "Results of point-cloud
preprocessing" (:data:`edgeradar.profile.paper.PAPER_ROWS` and ``PAPER_AP_3D``; RTX 3090 FPS,
K-Radar / Dual Radar). The claims are those the issue quotes: the proposed method beats every
baseline in BEV AP and 3D AP for each detector of its table, and ENS ranks a named row first.
"""

from __future__ import annotations

from ..profile.paper import PAPER_AP_3D, PAPER_ROWS
from .aggregate import exceeds
from .spec import TABLES

MODEL_NAMES = {"rtnh": "RTNH", "radarpillars": "RadarPillar-Net", "rpfa": "RPFA-Net",
               "pointpillars": "PointPillars", "mfnet": "MF-Net"}
METHOD_NAMES = {"cfar": "CA-CFAR", "percentile": "Percentile 5%", "p3dp": "P3DP", "none": "Not applied",
                "align": "Alignment", "doppdrive": "DoppDrive", "mfkde": "MF-KDE"}
PAPER_FPS_BASIS = "NVIDIA RTX 3090"

# table -> (the proposed method, the metrics it should win, the row ENS should rank first)
CLAIMS = {"tensor": ("p3dp", ("bev_ap", "ap_3d"), ("radarpillars", "p3dp")),
          "points": ("mfkde", ("bev_ap", "ap_3d"), ("mfnet", "mfkde"))}


def paper_row(model: str, method: str) -> dict | None:
    """The paper's BEV AP, 3D AP (%), FPS (RTX 3090) and ENS for a row; None if it does not print one."""
    if (model, method) not in PAPER_ROWS:
        return None
    bev, fps, ens_value = PAPER_ROWS[(model, method)]
    return {"bev_ap": bev, "ap_3d": PAPER_AP_3D[(model, method)], "fps": fps, "ens": ens_value}


def _word(difference: float | None, exceeds_spread: bool | None) -> str:
    """One comparison in words: ahead / behind (beyond the spread), within the spread, or with the spread unknown."""
    if difference is None:
        return "undefined"
    side = "ahead" if difference > 0 else "behind"
    if exceeds_spread is None:
        return f"{side} (spread unknown)"
    return side if exceeds_spread else "within the spread"


def _versus(row: dict, baseline: str, metric: str) -> str:
    d = row["differences"].get(baseline, {}).get(metric) or {"difference": None, "exceeds_spread": None}
    return _word(d["difference"], d["exceeds_spread"])


def _ens_versus(a: dict, b: dict) -> str:
    """ENS of two rows of any detectors, by the rule of :func:`~.aggregate.exceeds`."""
    return _word(a["ens"] - b["ens"], exceeds(a["ens"], a["spread"]["ens"], b["ens"], b["spread"]["ens"]))


def _verdict(comparisons) -> str:
    comparisons = list(comparisons)
    if all(c == "ahead" for c in comparisons):
        return "holds"
    if "undefined" in comparisons:
        return "undefined (a value is missing)"
    if "behind" in comparisons:
        return "does not hold"
    if all(c.startswith("ahead") for c in comparisons):
        return "holds on the means (one seed: spread unknown)"
    if "behind (spread unknown)" in comparisons:
        return "does not hold on the means (one seed: spread unknown)"
    return "not shown (within the spread)"


def check_claims(table: str, rows: list[dict]) -> list[dict]:
    """Each claim of ``table`` with a verdict: holds, does not hold, or not shown (within the spread)."""
    method, metrics, top = CLAIMS[table]
    out = []
    for model, methods in TABLES[table]:
        row = next((r for r in rows if r["model"] == model and r["preprocess"] == method), None)
        present = {r["preprocess"] for r in rows if r["model"] == model}
        baselines = [m for m in methods if m != method and m in present]
        if row is None or not baselines:
            continue
        details = {f"vs {b}, {m}": _versus(row, b, m) for b in baselines for m in metrics}
        out.append({"claim": f"{METHOD_NAMES[method]} beats {', '.join(METHOD_NAMES[b] for b in baselines)} in "
                             f"{' and '.join(metrics)} with {MODEL_NAMES[model]}",
                    "verdict": _verdict(details.values()), "details": details})
    ens_rows = [r for r in rows if r["ens"] is not None]
    claimed = next((r for r in ens_rows if (r["model"], r["preprocess"]) == top), None)
    if claimed is not None and len(ens_rows) > 1:
        best = max(ens_rows, key=lambda r: r["ens"])
        details = {f"vs {r['model']} + {r['preprocess']}": _ens_versus(claimed, r) for r in ens_rows if r is not claimed}
        out.append({"claim": f"ENS ranks {MODEL_NAMES[top[0]]} + {METHOD_NAMES[top[1]]} first",
                    "verdict": _verdict(details.values()),
                    "top": f"{MODEL_NAMES[best['model']]} + {METHOD_NAMES[best['preprocess']]}", "details": details})
    return out
