"""An experiment's rows in the paper's shape, beside the paper's numbers: a rich table or markdown text.

Each value is the mean over seeds, ``± spread`` (sample standard deviation) with two or more.
In each detector's group the best method of a column is marked: ``*`` when its lead over every
other method exceeds the spreads, ``~`` when it does not (noise at this number of seeds), and
nothing more with one seed (spread unknown).
"""

from __future__ import annotations

from .aggregate import COMPARED, best_in_group
from .paper import MODEL_NAMES, METHOD_NAMES, PAPER_FPS_BASIS, paper_row

# (key, header, format, scale): what a column shows
COLUMNS = (("bev_ap", "BEV AP [%]", "{:.2f}", 1.0), ("ap_3d", "3D AP [%]", "{:.2f}", 1.0),
           ("ap_adverse", "AP adverse [%]", "{:.2f}", 1.0), ("nds", "NDS", "{:.3f}", 1.0),
           ("fps", "FPS [Hz]", "{:.2f}", 1.0), ("ens", "ENS", "{:.2f}", 1.0),
           ("params", "params [M]", "{:.3f}", 1e-6), ("macs", "MACs [G]", "{:.3f}", 1e-9))
PAPER_COLUMNS = (("bev_ap", "paper BEV AP"), ("ap_3d", "paper 3D AP"), ("fps", "paper FPS"), ("ens", "paper ENS"))
LEGEND = ("mean over seeds ± sample standard deviation; in each detector's group the best method of a column is "
          "marked * when its lead over every other method exceeds the spreads, ~ when it does not (noise); "
          "AP at IoU 0.3 (BEV, 3D; AP adverse: BEV AP on the adverse-weather frames), NDS 0-1, "
          "ENS in NetScore's units (a, r, n in percent; p in millions, m in billions of MACs)")


def _value(row: dict, key: str, fmt: str, scale: float) -> str:
    v = row[key]
    if v is None:
        return "n/a"
    text = fmt.format(v * scale)
    s = row["spread"].get(key)
    return f"{text} ± {fmt.format(s * scale)}" if s is not None else text


def _mark(rows: list[dict], row: dict, key: str) -> str:
    if key not in COMPARED:
        return ""
    best, beyond = best_in_group(rows, row["model"], key)
    if best != row["preprocess"] or beyond is None:
        return ""
    return "*" if beyond else "~"


def table_lines(result: dict) -> tuple[list[str], list[list[str]]]:
    """(headers, rows of cell texts) of ``result`` (the experiment's JSON)."""
    headers = ["Detection model", "Preprocessing"] + [c[1] for c in COLUMNS] + [c[1] for c in PAPER_COLUMNS]
    out = []
    rows = result["rows"]
    for row in rows:
        paper = paper_row(row["model"], row["preprocess"]) or {}
        cells = [MODEL_NAMES[row["model"]], METHOD_NAMES[row["preprocess"]]]
        cells += [_value(row, k, f, s) + _mark(rows, row, k) for k, _, f, s in COLUMNS]
        cells += [f"{paper[k]:.2f}" if k in paper else "-" for k, _ in PAPER_COLUMNS]
        out.append(cells)
    return headers, out


def caption(result: dict) -> str:
    sizes = result.get("sizes", {})
    seeds = result["seeds"]
    return (f"{result['table']} preprocessing, {len(seeds)} seed(s) {seeds}; {result['data']['description']}; "
            f"{sizes.get('epochs')} epochs; FPS: {result['fps_basis']} (paper: {PAPER_FPS_BASIS})")


def markdown_table(result: dict) -> str:
    headers, rows = table_lines(result)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def rich_table(result: dict):
    from rich.table import Table

    headers, rows = table_lines(result)
    table = Table(title=caption(result), caption=LEGEND)
    for i, h in enumerate(headers):  # narrow terminals fold a cell onto two lines rather than cut it
        table.add_column(h, justify="left" if i < 2 else "right", overflow="fold")
    previous = None
    for r in rows:
        table.add_row(*([r[0] if r[0] != previous else ""] + r[1:]))
        previous = r[0]
    return table


def claims_text(result: dict, markdown: bool = True) -> str:
    bold = "**" if markdown else ""
    return "\n".join(f"- {c['claim']}: {bold}{c['verdict']}{bold}" for c in result["claims"]) + "\n"
