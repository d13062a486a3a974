"""Progress bars for long work (rich), silent when not on a terminal or when ``--json`` is asked."""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn


# how a progress field reads after the bar; other fields print as "name value"
FIELD_WORDS = {"now": "running {}", "done": "done {}", "per_s": "{:.3g}/s", "left_s": "~{:.0f} s left"}


def describe_fields(fields: dict) -> str:
    """``{"now": "cell-3", "per_s": 0.21}`` -> ``"running cell-3  0.21/s"``."""
    words = []
    for key, value in fields.items():
        if key in FIELD_WORDS and value is not None:
            words.append(FIELD_WORDS[key].format(value))
        else:
            words.append(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}")
    return "  ".join(words)


@contextlib.contextmanager
def progress_bar(description: str, total: int, enabled: bool = True) -> Iterator[Callable[..., None]]:
    """Yield ``advance(n=1, **fields)``; draws a bar on stderr when ``enabled`` and stderr is a terminal."""
    if not enabled or not sys.stderr.isatty():
        yield lambda n=1, **_: None
        return
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
               TextColumn("{task.fields[info]}")]
    with Progress(*columns, transient=False) as prog:
        task = prog.add_task(description, total=total, info="")

        def advance(n: int = 1, **fields) -> None:
            prog.update(task, advance=n, info=describe_fields(fields))

        yield advance
