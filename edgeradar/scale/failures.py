"""Items that failed for their own reason (a corrupt file), kept apart from the results and named at the end."""

from __future__ import annotations

import dataclasses
from typing import Sequence

from ..errors import EdgeRadarError


@dataclasses.dataclass(frozen=True)
class ItemFailed:
    """Stands in a result list where item ``index`` (called ``name``) failed; ``reason`` is one line."""

    index: int
    name: str
    reason: str

    def __str__(self) -> str:
        return self.reason


def reason_of(exc: BaseException) -> str:
    """One line: edgeradar's own errors are already one line; others get their type in front."""
    text = " ".join(str(exc).split())
    return text if isinstance(exc, EdgeRadarError) else f"{type(exc).__name__}: {text}"


def _named(failure: ItemFailed) -> str:
    """``name: reason``, or the reason alone when it names the item already (edgeradar's errors name their file)."""
    base = failure.name.replace("\\", "/").rsplit("/", 1)[-1]
    return failure.reason if base and base in failure.reason else f"{failure.name}: {failure.reason}"


class ItemsFailedError(EdgeRadarError):
    """Some items failed; the others were done. ``failures`` lists them in input order."""

    def __init__(self, failures: Sequence[ItemFailed], total: int, what: str = "items", done_note: str = "",
                 shown: int | None = 5):
        if shown is not None and shown < 1:
            raise ValueError(f"ItemsFailedError: shown must be None or at least 1, got {shown}")
        self.failures = list(failures)
        named = self.failures if shown is None else self.failures[:shown]
        more = f"; and {len(self.failures) - len(named)} more" if len(named) < len(self.failures) else ""
        shown_text = "; ".join(_named(f) for f in named)
        note = f" ({done_note})" if done_note else ""
        super().__init__(f"{len(self.failures)} of {total} {what} failed{note}: {shown_text}{more}")


def split_failures(results: Sequence) -> list[ItemFailed]:
    return [r for r in results if isinstance(r, ItemFailed)]


def raise_failures(results: Sequence, what: str = "items", done_note: str = "", shown: int | None = 5) -> list:
    """``results`` unchanged when none failed; else :class:`ItemsFailedError` naming the first ``shown``
    failed items (all of them with None) and counting the rest; its ``failures`` holds every one."""
    failed = split_failures(results)
    if failed:
        raise ItemsFailedError(failed, len(results), what, done_note, shown)
    return list(results)
