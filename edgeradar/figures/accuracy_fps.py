"""Figure: accuracy (BEV AP) versus FPS for every (model, preprocess) row of an experiment, with ENS and budgets.

Rows are those of ``edgeradar experiment``'s result (``rows.json``): ``model``, ``preprocess``,
``bev_ap`` (percent), ``fps``, ``ens``, ``spread`` (std across seeds, drawn as error bars where
known) and ``fps_basis`` (where the FPS was measured; the x axis says it). One colour per
preprocessing method, one marker per model, each point labelled with its ENS value. The budget lines
are the targets' screening rules (``[budget] min_fps`` and ``min_bev_ap`` of
``profiles/<target>.toml``, read with :func:`edgeradar.profile.load_target`). A row without an
FPS or a BEV AP cannot be placed: it is named in the figure, not dropped silently.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

from ..errors import FormatError
from ..profile import load_target
from ..profile.targets import REFERENCE_TARGETS
from ._canvas import canvas

BUDGET_TARGETS = REFERENCE_TARGETS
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
    if len(bases) == 1:  # wrapped: a basis is a sentence, wider than the axis
        return textwrap.fill(f"FPS ({bases[0]})", width=70)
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


def _legend(ax, colours: dict[str, str], markers: dict[str, str]) -> None:
    """Colour = preprocessing, marker = model (two short lists, not one entry per row), then the budget lines."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker="o", color=c, label=m) for m, c in colours.items()]
    handles += [Line2D([], [], ls="none", marker=k, color="0.35", label=m) for m, k in markers.items()]
    handles += [ln for ln in ax.lines if "budget" in ln.get_label()]
    ax.legend(handles=handles, fontsize=7, title="colour: preprocessing\nmarker: model", title_fontsize=7,
              loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)


def _draw_budgets(ax, budgets: list) -> None:
    for i, ((kind, value), names) in enumerate(_budget_lines(budgets).items()):
        draw = ax.axvline if kind == "fps" else ax.axhline
        draw(value, color="tab:red" if kind == "fps" else "tab:purple", ls=BUDGET_STYLES[i % 2], lw=1,
             label=f"{', '.join(names)} budget: " + (f"FPS >= {value:g}" if kind == "fps" else f"BEV AP >= {value:g} %"))


def _log_fps_axis(ax, fps: list[float], label: str) -> None:
    from matplotlib.ticker import FuncFormatter

    ax.set_xscale("log")
    if fps and min(fps) > 0:
        ax.set_xlim(min(fps) / 1.5, max(fps) * 1.5)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(_minor_label))
    ax.set_xlabel(label)


def plot_accuracy_fps(rows: list[dict], path: str | Path, *, targets: tuple[str, ...] = BUDGET_TARGETS,
                      title: str = "", record: dict | None = None) -> Path:
    """One point per row at (fps, bev_ap), labelled with its ENS; colour by preprocess, marker by model."""
    colours = {m: f"C{i % 10}" for i, m in enumerate(dict.fromkeys(str(r.get("preprocess")) for r in rows))}
    markers = {m: MARKERS[i % len(MARKERS)] for i, m in enumerate(dict.fromkeys(str(r.get("model")) for r in rows))}
    budgets = [load_target(t) for t in targets]
    with canvas(path, 1, (8.5, 5.0), record) as (fig, (ax,)):
        unplaced, placed_fps = [], []
        for r in rows:
            fps, ap, ens = _number(r, "fps"), _number(r, "bev_ap"), _number(r, "ens")
            name = f"{r.get('model')} + {r.get('preprocess')}"
            if fps is None or ap is None or fps <= 0:
                unplaced.append(f"{name} ({', '.join(k for k in PLACED if _number(r, k) is None) or 'fps <= 0'})")
                continue
            placed_fps.append(fps)
            colour = colours[str(r.get("preprocess"))]
            ax.errorbar([fps], [ap], xerr=_spread(r, "fps"), yerr=_spread(r, "bev_ap"), fmt="none", ecolor=colour,
                        alpha=0.5, lw=1)
            ax.scatter([fps], [ap], s=45, color=colour, marker=markers[str(r.get("model"))], label=name, zorder=3)
            ax.annotate("null" if ens is None else f"{ens:.1f}", (fps, ap), fontsize=6.5, xytext=(4, 3),
                        textcoords="offset points")
        _draw_budgets(ax, budgets)
        if unplaced:
            ax.text(0.01, 0.01, "not placed (no value): " + "; ".join(unplaced), transform=ax.transAxes,
                    fontsize=6.5, va="bottom", wrap=True)
        _log_fps_axis(ax, placed_fps + [t.budget.min_fps for t in budgets], _fps_label(rows))
        ax.set_ylabel("BEV AP (%)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(title or "BEV AP versus FPS; labels: ENS (NetScore's units)", fontsize=9)
        _legend(ax, colours, markers)
    return Path(path)
