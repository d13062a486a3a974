"""The paper's Tables I and II beside our profiles: estimated FPS vs measured, and what ENS's units could be.

``python -m edgeradar.profile.paper PROFILE.json`` reads an ``edgeradar profile --json`` output
whose candidates are our models with the paper's preprocessing (checkpoint or bundle names
``<model>_<method>``) and prints two markdown tables:

1. the target's FPS estimate beside the paper's RTX 3090 FPS and their ratio;
2. for each unit choice, the geometric mean sqrt(r n) of the two terms the paper does not print
   that its ENS column would need, given the row's BEV AP (as a) and our models' p and m. A
   unit choice reproduces the paper only if that value is a plausible percentage (or
   fraction) and behaves alike across rows; nothing here is fitted.
"""

from __future__ import annotations

import json
import math
import sys

# (model, method) -> (BEV AP %, FPS on an RTX 3090, ENS "%"), paper Tables I and II
PAPER_ROWS = {
    ("rtnh", "cfar"): (64.42, 22.87, 52.64), ("rtnh", "percentile"): (64.89, 22.65, 53.84),
    ("rtnh", "p3dp"): (66.58, 25.60, 54.21),
    ("radarpillars", "cfar"): (63.67, 36.45, 64.18), ("radarpillars", "percentile"): (57.63, 36.56, 63.49),
    ("radarpillars", "p3dp"): (65.86, 27.29, 64.43),
    ("rpfa", "cfar"): (47.53, 32.53, 60.62), ("rpfa", "percentile"): (48.59, 35.50, 61.58),
    ("rpfa", "p3dp"): (64.33, 27.04, 64.26),
    ("pointpillars", "none"): (33.30, 88.09, 48.55), ("pointpillars", "align"): (33.60, 33.89, 48.76),
    ("pointpillars", "doppdrive"): (33.65, 31.28, 49.02), ("pointpillars", "mfkde"): (33.68, 29.57, 49.35),
    ("radarpillars", "none"): (34.14, 63.48, 49.00), ("radarpillars", "align"): (34.29, 28.56, 49.08),
    ("radarpillars", "doppdrive"): (37.05, 26.48, 50.26), ("radarpillars", "mfkde"): (38.17, 25.15, 50.92),
    ("rpfa", "none"): (26.97, 65.05, 46.45), ("rpfa", "align"): (31.79, 25.31, 48.31),
    ("rpfa", "doppdrive"): (32.54, 24.47, 48.59), ("rpfa", "mfkde"): (32.92, 25.19, 50.03),
    ("mfnet", "align"): (40.51, 25.31, 53.15), ("mfnet", "doppdrive"): (40.44, 23.28, 53.10),
    ("mfnet", "mfkde"): (40.16, 21.29, 54.17),
}
# (model, method) -> 3D AP %, the same tables' fourth column
PAPER_AP_3D = {
    ("rtnh", "cfar"): 55.47, ("rtnh", "percentile"): 56.05, ("rtnh", "p3dp"): 59.99,
    ("radarpillars", "cfar"): 54.12, ("radarpillars", "percentile"): 54.10, ("radarpillars", "p3dp"): 55.69,
    ("rpfa", "cfar"): 39.67, ("rpfa", "percentile"): 46.05, ("rpfa", "p3dp"): 53.99,
    ("pointpillars", "none"): 31.05, ("pointpillars", "align"): 32.57, ("pointpillars", "doppdrive"): 32.64,
    ("pointpillars", "mfkde"): 32.72,
    ("radarpillars", "none"): 33.63, ("radarpillars", "align"): 33.85, ("radarpillars", "doppdrive"): 33.98,
    ("radarpillars", "mfkde"): 32.94,
    ("rpfa", "none"): 25.99, ("rpfa", "align"): 31.59, ("rpfa", "doppdrive"): 31.95, ("rpfa", "mfkde"): 32.14,
    ("mfnet", "align"): 33.77, ("mfnet", "doppdrive"): 34.84, ("mfnet", "mfkde"): 39.21,
}
# accuracy scale (percent or fraction) x (p, m) scale (NetScore's millions / billions, or raw counts)
UNIT_CHOICES = {"a, r, n in %; p in M, m in G (NetScore)": (1.0, 1e6, 1e9),
                "a, r, n as fractions; p in M, m in G": (0.01, 1e6, 1e9),
                "a, r, n in %; p, m raw counts": (1.0, 1.0, 1.0),
                "a, r, n as fractions; p, m raw counts": (0.01, 1.0, 1.0)}


def implied_rn(ens_value: float, ap: float, params: float, macs: float, acc_scale: float, p_scale: float,
               m_scale: float) -> float:
    """sqrt(r n) that makes 20 log10(a^2 r^2 n^2 / sqrt(p m)) equal ``ens_value`` (same units as a)."""
    a = ap * acc_scale
    log_rn = (ens_value / 20 - 2 * math.log10(a) + 0.5 * math.log10(params / p_scale)
              + 0.5 * math.log10(macs / m_scale)) / 2
    return 10 ** (log_rn / 2)


def _rows(profile: dict):
    for c in profile["candidates"]:
        key = (c["model"], c["preprocess"])
        if key in PAPER_ROWS:
            yield c, PAPER_ROWS[key]


def tables(profile: dict) -> str:
    t = profile["target"]["name"]
    out = [f"| model | preprocessing | params | detector MACs (G) | preprocessing MACs (G) | {t} estimate (FPS) | "
           "paper, RTX 3090 (FPS) | estimate / paper |", "|---|---|---|---|---|---|---|---|"]
    for c, (ap, fps, ens_value) in _rows(profile):
        pre = c["counts"]["frame"].get("preprocess", {}).get("macs", 0)
        out.append(f"| {c['model']} | {c['preprocess']} | {c['params']:,} | {c['macs'] / 1e9:.2f} | {pre / 1e9:.3f} | "
                   f"{c['fps']:.1f} | {fps:.2f} | {c['fps'] / fps:.1f} |")
    out += ["", "| model | preprocessing | paper BEV AP | paper ENS | " + " | ".join(UNIT_CHOICES) + " |",
            "|---|---|---|---|" + "---|" * len(UNIT_CHOICES)]
    for c, (ap, fps, ens_value) in _rows(profile):
        cells = [f"{implied_rn(ens_value, ap, c['params'], c['macs'], *u):.3g}" for u in UNIT_CHOICES.values()]
        out.append(f"| {c['model']} | {c['preprocess']} | {ap} | {ens_value} | " + " | ".join(cells) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    print(tables(json.loads(open(sys.argv[1]).read())))
