"""Figure: accuracy (BEV AP) versus FPS for every (model, preprocess) row of an experiment, with ENS and budgets.

Rows are those of ``edgeradar experiment``'s result (``rows.json``): ``model``, ``preprocess``,
``bev_ap`` (percent), ``fps``, ``ens``, ``spread`` (std across seeds, drawn as error bars where
known) and ``fps_basis`` (where the FPS was measured; the x axis says it). One colour per
preprocessing method, one marker per model, each point labelled with its ENS. The budget lines
are the targets' screening rules (``[budget] min_fps`` and ``min_bev_ap`` of
``profiles/<target>.toml``, read with :func:`edgeradar.profile.load_target`). A row without an
FPS or a BEV AP cannot be placed: it is named in the figure, not dropped silently.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import FormatError
from ..profile import load_target
from ._canvas import canvas

BUDGET_TARGETS = ("rtx3090", "cpu-here")
BUDGET_STYLES = ("--", ":")  # alternate, so that lines of different targets tell apart
MARKERS = "osD^vP*X"
PLACED = ("fps", "bev_ap")  # what a row needs to be drawn


def _number(row: dict, key: str) -> float | None:
    value = row.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FormatError(f"row {row.get('model')}+{row.get('preprocess')}: {key} must be a number or null, "
                          f"got {value!r}")
    return float(value)


def _spread(row: dict, key: str) -> float | None:
    spread = row.get("spread") or {}
    return _number(spread, key) if isinstance(spread, dict) else None


def _fps_label(rows: list[dict]) -> str:
    bases = sorted({str(r["fps_basis"]) for r in rows if r.get("fps_basis")})
    if len(bases) == 1:
        return f"FPS ({bases[0]})"
    return "FPS (as each row's fps_basis says)" if bases else "FPS"


def _minor_label(value: float, _pos) -> str:
    """Plain numbers at 2 and 5 times a power of ten (a log axis's 10^0 style is hard to read)."""
    mantissa = value / 10 ** math.floor(math.log10(value)) if value > 0 else 0
    return f"{value:g}" if round(mantissa) in (2, 5) else ""


def _budget_lines(budgets: list) -> dict[tuple[str, float], list[str]]:
    """(kind, value) -> the targets whose budget draws that line (targets with equal budgets share it)."""
    lines: dict[tuple[str, float], list[str]] = {}
    for target in budgets:
        lines.setdefault(("fps", target.budget.min_fps), []).append(target.name)
        lines.setdefault(("bev_ap", target.budget.min_bev_ap), []).append(target.name)
    return lines


def plot_accuracy_fps(rows: list[dict], path: str | Path, *, targets: tuple[str, ...] = BUDGET_TARGETS,
                      title: str = "", record: dict | None = None) -> Path:
    """One point per row at (fps, bev_ap), labelled ``model + preprocess, ENS``; one budget pair per target."""
    models = list(dict.fromkeys(str(r.get("model")) for r in rows))
    methods = list(dict.fromkeys(str(r.get("preprocess")) for r in rows))
    budgets = [load_target(t) for t in targets]
    with canvas(path, 1, (7.5, 5.0), record) as (fig, (ax,)):
        from matplotlib.ticker import FuncFormatter  # after canvas() chose the Agg backend

        colours = {m: f"C{i % 10}" for i, m in enumerate(methods)}
        unplaced, placed_fps = [], []
        for r in rows:
            fps, ap = _number(r, "fps"), _number(r, "bev_ap")
            name = f"{r.get('model')} + {r.get('preprocess')}"
            if fps is None or ap is None or fps <= 0:
                unplaced.append(f"{name} ({', '.join(k for k in PLACED if _number(r, k) is None) or 'fps <= 0'})")
                continue
            placed_fps.append(fps)
            ax.errorbar([fps], [ap], xerr=_spread(r, "fps"), yerr=_spread(r, "bev_ap"), fmt="none",
                        ecolor=colours[str(r.get("preprocess"))], alpha=0.5, lw=1)
            ax.scatter([fps], [ap], s=45, color=colours[str(r.get("preprocess"))],
                       marker=MARKERS[models.index(str(r.get("model"))) % len(MARKERS)], label=name, zorder=3)
            ens = _number(r, "ens")
            ax.annotate(f"{name}\nENS {ens:.1f}" if ens is not None else f"{name}\nENS null", (fps, ap),
                        fontsize=6.5, xytext=(4, 3), textcoords="offset points")
        for i, ((kind, value), names) in enumerate(_budget_lines(budgets).items()):
            draw = ax.axvline if kind == "fps" else ax.axhline
            draw(value, color="tab:red" if kind == "fps" else "tab:purple", ls=BUDGET_STYLES[i % 2], lw=1,
                 label=f"{', '.join(names)} budget: " + (f"FPS >= {value:g}" if kind == "fps" else
                                                         f"BEV AP >= {value:g} %"))
        if unplaced:
            ax.text(0.01, 0.01, "not placed (no value): " + "; ".join(unplaced), transform=ax.transAxes,
                    fontsize=6.5, va="bottom", wrap=True)
        ax.set_xscale("log")
        xs = placed_fps + [t.budget.min_fps for t in budgets]
        if xs and min(xs) > 0:
            ax.set_xlim(min(xs) / 2, max(xs) * 3)  # room for the labels
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(_minor_label))
        ax.set_xlabel(_fps_label(rows))
        ax.set_ylabel("BEV AP (%)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(title or "BEV AP versus FPS; labels: ENS (NetScore's units)", fontsize=9)
        ax.legend(fontsize=6.5, loc="upper right", ncol=2)
    return Path(path)
