"""``edgeradar profile``: count, time, score and screen candidates for one target; the JSON object.

Shape (``--json``)::

    {"target": {..the profile..}, "units": {..each field's unit.., "ens": {..ENS's units..}},
     "candidates": [{"name", "path", "kind", "model", "preprocess", "params", "macs",
                     "counts": {"frame": {"preprocess": {..}, "detector": {..}}, "capacity": {..}},
                     "latency": {"stages", "total", "fps", "basis"}, "fps", "memory_mb", "memory_basis",
                     "accuracy": {"bev_ap", "ap_3d", "ap_adverse", "nds"} | null,
                     "ens", "ens_terms", "ens_reason", "passed", "rules", "reasons", "rank"}],
     "recommended": name | null, "recommendation_reason": ".."}

``params`` and ``macs`` are the detector's (ENS's p and m: MACs at the representative
frame); ``counts`` holds both graphs at the frame and at capacity.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .._io import read_json
from ..errors import ConfigError, FormatError
from .candidates import count_candidate, discover, kind_of
from .ens import UNITS

# the units of the JSON's own fields (ENS's terms are rescaled inside ens(): "ens" says how)
FIELD_UNITS = {"params": "count (trainable weights)", "macs": "count of multiply-accumulates (1 MAC = 2 FLOPs)",
               "fps": "frames per second", "latency": "milliseconds (median_ms, p99_ms)", "memory_mb": "megabytes",
               "bev_ap, ap_3d, ap_adverse": "percent (0-100)", "nds": "fraction (0-1)",
               "bytes_moved": "bytes", "ens": UNITS}
from .latency import read_measured, roofline, time_stages
from .screening import recommend, score, screen
from .targets import Target, load_target


EVAL_NUMBERS = ("bev_ap", "ap_3d", "nds", "adverse.bev_ap", "by_weather.normal.bev_ap")  # what the profile reads


def _number_at(doc: dict, dotted: str, path: Path) -> None:
    """Refuse a value the profile reads that is neither a number nor null (absent along the way is null)."""
    value = doc
    for i, key in enumerate(dotted.split(".")):
        if value is None:
            return
        if not isinstance(value, dict):
            raise FormatError(f"{path}: {'.'.join(dotted.split('.')[:i])} must be an object, got {value!r}")
        value = value.get(key)
    if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
        raise FormatError(f"{path}: {dotted} must be a number or null, got {value!r}")


def _read_eval(path: Path) -> dict:
    doc = read_json(path, "eval")
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: expected one JSON object (edgeradar eval --json output)")
    for key in ("bev_ap", "ap_3d", "nds", "by_weather", "adverse"):
        if key not in doc:
            raise FormatError(f"{path}: missing key {key} (expected edgeradar eval --json output)")
    for dotted in EVAL_NUMBERS:
        _number_at(doc, dotted, path)
    return doc


def _evaluate(counted, data: Path, progress) -> dict | None:
    from ..eval.bundle_eval import evaluate_bundle
    from ..eval.model_eval import evaluate_checkpoint

    if counted.kind == "onnx":
        return None  # a bare graph carries no decoding: nothing to evaluate
    fn = evaluate_bundle if counted.kind == "bundle" else evaluate_checkpoint
    return fn(counted.path, data, progress=progress)


def _accuracy(ev: dict | None) -> dict | None:
    if ev is None:
        return None
    return {"bev_ap": ev["bev_ap"], "ap_3d": ev["ap_3d"],
            "ap_adverse": ev["adverse"]["bev_ap"] if ev.get("adverse") else None, "nds": ev["nds"]}


MEASURED_CLAIMS = ("model", "preprocess", "precision")  # what a bench says it timed, checked against its candidate
MATCHING_KEYS = (*MEASURED_CLAIMS, "file")  # a --measured record's keys for matching it to its candidate


def _latency(counted, target: Target, measured: dict | None, repeat: int, warmup: int, progress) -> dict:
    if measured is not None:  # what matched it to the candidate is not latency
        return {k: v for k, v in measured.items() if k not in MATCHING_KEYS}
    if target.latency == "measure":
        out = time_stages(counted.stages, repeat=repeat, warmup=warmup, progress=progress)
        out["basis"] += f"; runs {counted.timing}"
        return out
    return roofline({k: v for k, v in counted.frame.items()}, target)


def _steps(advance: Callable[..., None], what: str) -> Callable[..., None]:
    """A ``progress(n)`` for the work inside one step: says how far it is without moving the bar."""
    done = [0]

    def step(n: int = 1, **_) -> None:
        done[0] += n
        advance(0, now=f"{what} {done[0]}")
    return step


def _match_measured(files: list[Path], paths: list[Path]) -> dict[int, dict]:
    out = {}
    for f in files:
        m = read_measured(f)
        hits = [i for i, p in enumerate(paths) if Path(m["bundle"]).resolve() == p.resolve()] or \
               [i for i, p in enumerate(paths) if Path(m["bundle"]).name == p.name]
        if len(hits) != 1:
            raise FormatError(f"{f}: its bundle {m['bundle']!r} matches {len(hits)} of the candidates; expected one")
        if hits[0] in out:
            raise FormatError(f"{f}: a second --measured file for candidate {paths[hits[0]]} (the first: "
                              f"{out[hits[0]]['file']}); give one per candidate")
        out[hits[0]] = {**m, "file": str(f)}
    return out


def _check_measured_is_of(m: dict, candidate: str, claims: dict) -> None:
    """Refuse a bench JSON whose model, preprocessing or precision is not the candidate's ``claims`` (where
    both are known)."""
    for key in MEASURED_CLAIMS:
        said, actual = m.get(key), claims.get(key)
        if said is not None and actual is not None and said != actual:
            raise FormatError(f"{m['file']}: measured {key} {said!r}, but candidate {candidate} has {actual!r}; "
                              f"--measured takes the bench of that candidate's bundle")


def _bundle_claims(path: Path) -> dict | None:
    """A bundle's model, preprocessing and detector precision from its manifest (cheap: no graph is read)."""
    if not (path.is_dir() and (path / "manifest.json").is_file()):
        return None
    from edgeradar_runtime import bundle_format

    manifest = bundle_format.read_manifest(path)
    return {"model": manifest["model"].get("name"), "preprocess": manifest["preprocess"].get("method"),
            "precision": bundle_format.bundle_precision(manifest)}


def profile_candidates(candidates: list[Path], target: str | Path, *, data: Path | None = None,
                       evals: list[Path] | None = None, measured: list[Path] | None = None,
                       dims: dict[str, int] | None = None, repeat: int = 20, warmup: int = 3,
                       progress: Callable[..., None] | None = None) -> dict:
    """Profile ``candidates`` (none: every bundle under the current folder) against ``target``.

    ``progress(n, now=...)`` is called as each candidate is counted, evaluated and timed (3 steps each),
    and with ``n = 0`` for each frame evaluated and each timed run (``now`` says which).
    """
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ConfigError(f"profile: --repeat must be at least 1, got {repeat!r}")
    tgt = load_target(target)
    paths = discover([Path(p) for p in candidates])
    for path in paths:  # every candidate's kind before any work (a stray .json among them is refused here)
        kind_of(path)
    evals = list(evals or [])
    if evals and data is not None:
        raise FormatError("profile: give --data DIR or --eval FILE.json, not both")
    if evals and len(evals) != len(paths):
        raise FormatError(f"profile: {len(evals)} --eval file(s) for {len(paths)} candidate(s); give one per "
                          f"candidate, in the same order")
    eval_docs = [_read_eval(e) for e in evals]
    by_index = _match_measured(list(measured or []), paths)
    for i, m in by_index.items():  # bundles say what they are in their manifests: checked before any work
        claims = _bundle_claims(paths[i])
        if claims is not None:
            _check_measured_is_of(m, str(paths[i]), claims)
    advance = progress or (lambda *a, **k: None)
    rows = []
    for i, path in enumerate(paths):
        advance(0, now=f"{path.name}: counting")
        counted = count_candidate(path, dims)
        if i in by_index and counted.kind == "checkpoint":  # known once it is read (bundles: checked above)
            _check_measured_is_of(by_index[i], counted.path, {"model": counted.model,
                                                               "preprocess": counted.preprocess})
        advance(1, now=f"{path.name}: evaluating")
        ev = eval_docs[i] if eval_docs else \
            (_evaluate(counted, data, _steps(advance, f"{path.name}: evaluating, frame")) if data is not None else None)
        advance(1, now=f"{path.name}: timing")
        latency = _latency(counted, tgt, by_index.get(i), repeat, warmup, _steps(advance, f"{path.name}: timing, run"))
        advance(1)
        det = counted.frame["detector"]
        ens_value, terms, reason = score(ev, det.params, det.macs)
        if ev is None and counted.kind == "onnx" and (data is not None or eval_docs):
            reason = "a bare ONNX file carries no decoding, so it cannot be evaluated"
        memory = latency.get("peak_rss_mb") if latency.get("peak_rss_mb") is not None else \
            max(c.memory_mb for c in counted.frame.values())
        accuracy = _accuracy(ev)
        row = {"name": counted.name, "path": counted.path, "kind": counted.kind, "model": counted.model,
               "preprocess": counted.preprocess, "params": det.params, "macs": det.macs,
               "counts": {"frame": {k: v.to_dict() for k, v in counted.frame.items()},
                          "capacity": {k: v.to_dict() for k, v in counted.capacity.items()}},
               "latency": latency, "fps": latency["fps"], "memory_mb": memory,
               "memory_basis": "measured peak RSS" if latency.get("peak_rss_mb") is not None else
               "estimate: weights + the largest op's inputs and outputs (a lower bound)",
               "accuracy": accuracy, "ens": ens_value, "ens_terms": terms, "ens_reason": reason, "rank": None}
        row.update(screen(latency["fps"], accuracy["bev_ap"] if accuracy else None, det.params, memory, tgt))
        rows.append(row)
    name, why = recommend(rows)
    return {"target": tgt.to_dict(), "units": FIELD_UNITS, "candidates": rows, "recommended": name,
            "recommendation_reason": why}
