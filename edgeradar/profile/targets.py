"""Hardware targets as data: ``profiles/<name>.toml``, read with Python 3.11's ``tomllib``.

A target file::

    name = "rtx3090"
    description = "..."
    latency = "estimate"            # "estimate" (roofline) or "measure" (onnxruntime on this machine)

    [compute]                       # peak throughput; required for latency = "estimate"
    fp32_tflops = 35.58
    fp16_tflops = 71.16             # optional
    int8_tops = 284.0               # optional
    [memory]
    bandwidth_gb_s = 936.2          # required for latency = "estimate"
    capacity_gb = 24.0
    [power]
    watts = 350.0
    [roofline]                      # assumptions of the estimate (latency = "estimate")
    precision = "fp32"              # which peak the estimate uses
    op_overhead_us = 5.0            # fixed cost per op (kernel launch), microseconds
    [budget]                        # the screening rules
    min_fps = 10.0
    min_bev_ap = 30.0               # percent
    max_params = 5e6                # raw count
    max_memory_mb = 1024.0
    [sources]                       # where the figures come from (free text per key): one entry for each
    compute = "..."                 # of [compute], [memory], [power] the file has
    memory = "..."
    power = "..."

``--target NAME`` looks for ``NAME.toml`` in the shipped profiles (installed with the
package as ``edgeradar/profile/profiles``; the repository's ``profiles/`` folder in an
editable install), ``--target path/to/file.toml`` reads that file. A malformed file is a
:class:`~edgeradar.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

from ..errors import ConfigError

# the two targets the demo and the figures compare against: the paper's desktop GPU (a roofline estimate) and this
# machine (measured)
REFERENCE_TARGETS = ("rtx3090", "cpu-here")
LATENCY_MODES = ("estimate", "measure")
HARDWARE_TABLES = ("compute", "memory", "power")  # each one present needs its sources.<table> entry
PRECISIONS = {"fp32": "fp32_tflops", "fp16": "fp16_tflops", "int8": "int8_tops"}


@dataclasses.dataclass(frozen=True)
class Budget:
    min_fps: float
    min_bev_ap: float
    max_params: float
    max_memory_mb: float


@dataclasses.dataclass(frozen=True)
class Target:
    name: str
    description: str
    latency: str
    peak_tera: dict            # {"fp32_tflops": .., "fp16_tflops": .., "int8_tops": ..} (present ones)
    bandwidth_gb_s: float | None
    capacity_gb: float | None
    watts: float | None
    precision: str
    op_overhead_us: float
    budget: Budget
    sources: dict
    path: str

    @property
    def peak_macs_per_s(self) -> float:
        """Peak multiply-accumulates per second at the roofline precision (1 MAC = 2 ops)."""
        return self.peak_tera[PRECISIONS[self.precision]] * 1e12 / 2

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["budget"] = dataclasses.asdict(self.budget)
        return d


def shipped_profiles_dir() -> Path:
    """Where the shipped ``*.toml`` live: the ``edgeradar.profile.profiles`` package data (installed from the
    repository's ``profiles/``), else ``profiles/`` beside the source tree."""
    import importlib.resources

    try:
        packaged = Path(str(importlib.resources.files("edgeradar.profile.profiles")))
        if any(packaged.glob("*.toml")):
            return packaged
    except (ModuleNotFoundError, TypeError):
        pass
    return Path(__file__).resolve().parent.parent.parent / "profiles"


def shipped_targets() -> list[str]:
    return sorted(p.stem for p in shipped_profiles_dir().glob("*.toml"))


def resolve_target(spec: str | Path) -> Path:
    """A target name (shipped profile) or a path to a ``.toml`` file."""
    p = Path(spec)
    if p.suffix == ".toml" or p.parent != Path("."):
        if not p.is_file():
            raise ConfigError(f"{p}: target file not found")
        return p
    candidate = shipped_profiles_dir() / f"{spec}.toml"
    if not candidate.is_file():
        raise ConfigError(f"unknown target {str(spec)!r}; shipped targets: {', '.join(shipped_targets())} "
                          f"(or give a path to a .toml file)")
    return candidate


def _get(table: dict, key: str, path: Path, section: str, kind, required: bool = True, positive: bool = False):
    """``table[key]`` checked: a number is finite and >= 0 (> 0 where ``positive``: a rate the latency divides by)."""
    where = f"{section}.{key}" if section else key
    if key not in table:
        if required:
            raise ConfigError(f"{path}: missing key {where}")
        return None
    value = table[key]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: {where} must be a number, got {value!r} ({type(value).__name__})")
        if not math.isfinite(value):
            raise ConfigError(f"{path}: {where} must be a finite number, got {value!r}")
        if value < 0 or (positive and value == 0):
            raise ConfigError(f"{path}: {where} must be {'> 0' if positive else '>= 0'}, got {value!r}")
        return float(value)
    if not isinstance(value, kind):
        raise ConfigError(f"{path}: {where} must be a {kind.__name__}, got {value!r} ({type(value).__name__})")
    return value


def _section(doc: dict, name: str, path: Path, required: bool = True) -> dict:
    if name not in doc:
        if required:
            raise ConfigError(f"{path}: missing table [{name}]")
        return {}
    if not isinstance(doc[name], dict):
        raise ConfigError(f"{path}: {name} must be a table [{name}], got {doc[name]!r}")
    return doc[name]


def _known_keys() -> dict[str, tuple[str, ...]]:
    """The keys each table may hold ("" = the top level; [sources] is free text per key)."""
    return {"": ("name", "description", "latency", "compute", "memory", "power", "roofline", "budget", "sources"),
            "compute": tuple(PRECISIONS.values()), "memory": ("bandwidth_gb_s", "capacity_gb"), "power": ("watts",),
            "roofline": ("precision", "op_overhead_us"), "budget": tuple(f.name for f in dataclasses.fields(Budget))}


def _refuse_unknown_keys(doc: dict, path: Path) -> None:
    """A misspelt key is refused rather than silently ignored (its figure would be dropped)."""
    for table, known in _known_keys().items():
        entries = doc if not table else doc.get(table)
        for key in (entries if isinstance(entries, dict) else {}):
            if key not in known:
                where = f"{table}.{key}" if table else key
                raise ConfigError(f"{path}: unknown key {where} (known here: {', '.join(known)})")


def _key_at(text: str, message: str) -> str:
    """``" (key NAME)"`` for the ``key = value`` line a tomllib message points at; '' when it is no such line."""
    found = re.search(r"at line (\d+)", message)
    lines = text.splitlines()
    if not found or not 0 < int(found.group(1)) <= len(lines):
        return ""
    key, eq, _ = lines[int(found.group(1)) - 1].partition("=")
    return f" (key {key.strip()})" if eq and key.strip() else ""


def load_target(spec: str | Path) -> Target:
    """Read and validate a target (name or path); errors are one line naming the file and the key."""
    path = resolve_target(spec)
    try:
        text = path.read_text()
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}{_key_at(text, str(exc))}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (TOML expected)") from None
    _refuse_unknown_keys(doc, path)
    latency = _get(doc, "latency", path, "", str)
    if latency not in LATENCY_MODES:
        raise ConfigError(f"{path}: latency must be one of {', '.join(LATENCY_MODES)}, got {latency!r}")
    estimate = latency == "estimate"
    compute = _section(doc, "compute", path, required=estimate)
    memory = _section(doc, "memory", path, required=estimate)
    roofline = _section(doc, "roofline", path, required=estimate)
    budget_t = _section(doc, "budget", path)
    sources = _section(doc, "sources", path)
    peak = {k: v for k in PRECISIONS.values()
            if (v := _get(compute, k, path, "compute", float, required=estimate and k == "fp32_tflops",
                          positive=True)) is not None}
    precision = _get(roofline, "precision", path, "roofline", str, required=False) or "fp32"
    if precision not in PRECISIONS:
        raise ConfigError(f"{path}: roofline.precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if estimate and PRECISIONS[precision] not in peak:
        raise ConfigError(f"{path}: missing key compute.{PRECISIONS[precision]} (roofline.precision is {precision})")
    for key, value in sources.items():
        if not isinstance(value, str):
            raise ConfigError(f"{path}: sources.{key} must be text naming a source, got {value!r}")
    if not sources:
        raise ConfigError(f"{path}: [sources] names no source for the hardware figures")
    for table in HARDWARE_TABLES:
        if doc.get(table) and table not in sources:
            raise ConfigError(f"{path}: missing key sources.{table} (name the source of the [{table}] figures)")
    return Target(
        name=_get(doc, "name", path, "", str), description=_get(doc, "description", path, "", str),
        latency=latency, peak_tera=peak,
        bandwidth_gb_s=_get(memory, "bandwidth_gb_s", path, "memory", float, required=estimate, positive=True),
        capacity_gb=_get(memory, "capacity_gb", path, "memory", float, required=False),
        watts=_get(_section(doc, "power", path, required=False), "watts", path, "power", float, required=False),
        precision=precision,
        op_overhead_us=_get(roofline, "op_overhead_us", path, "roofline", float, required=estimate) or 0.0,
        budget=Budget(*(_get(budget_t, k, path, "budget", float) for k in
                        ("min_fps", "min_bev_ap", "max_params", "max_memory_mb"))),
        sources=dict(sources), path=str(path))
