"""What an experiment runs: the paper's two tables as data, the run sizes, one cell's spec.

A table is rows of (detector, preprocessing) as the paper prints them (Tables "Results of
tensor preprocessing" and "Results of point-cloud preprocessing"); a cell is one row at one
seed. :class:`CellSpec` holds everything a cell's result depends on. Its
:meth:`~CellSpec.config_hash` names the cell's cache folder from everything but how the bundle
is timed (:data:`MEASUREMENT_FIELDS`): a cell with the same hash is never trained or evaluated
again, and one asked for another benchmark size is timed again in the same folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from edgeradar_runtime.bench import DEFAULT_FRAMES, DEFAULT_WARMUP

from .. import __version__
from .._config import Flag, Interval, ValidatedConfig, positive
from ..errors import ConfigError
from ..models.registry import MODELS
from ..preprocess.point_methods import POINT_METHODS
from ..preprocess.tensor_methods import TENSOR_METHODS

# the paper's rows, in its order: table -> ((model, (preprocessing, ...)), ...)
TABLES: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "tensor": (("rtnh", ("cfar", "percentile", "p3dp")),
               ("radarpillars", ("cfar", "percentile", "p3dp")),
               ("rpfa", ("cfar", "percentile", "p3dp"))),
    "points": (("pointpillars", ("none", "align", "doppdrive", "mfkde")),
               ("radarpillars", ("none", "align", "doppdrive", "mfkde")),
               ("rpfa", ("none", "align", "doppdrive", "mfkde")),
               ("mfnet", ("align", "doppdrive", "mfkde"))),
}
TABLE_METHODS = {"tensor": TENSOR_METHODS, "points": POINT_METHODS}  # which registry a table's methods come from

# Reduced detector widths: one block per BEV stage, 16 to 32 channels (RTNH-style is small already and keeps its
# own). The paper's widths cost 30-130 s per model and epoch over 200 frames here (README "Measured here"); these,
# with 0.8 m pillars (RunSizes.pillar_size_m), are what lets every row train at three seeds on two shared cores.
REDUCED_WIDTHS: dict[str, dict | None] = {
    "pointpillars": {"pfn_channels": 16, "channels": [16, 32, 32], "layers": [1, 1, 1], "upsample_channels": 16},
    "radarpillars": {"channels": 16, "embed": 16, "layers": [1, 1, 1]},
    "rpfa": {"pillar_channels": 16, "channels": [16, 32, 32], "layers": [1, 1, 1], "upsample_channels": 16},
    "mfnet": {"pfn_channels": 16, "channels": [16, 32, 32], "layers": [1, 1, 1], "upsample_channels": 16},
    "rtnh": None,
}


@dataclasses.dataclass(frozen=True)
class RunSizes(ValidatedConfig):
    """How big a run is: the simulated data, the training, the FPS benchmark.

    Parameters
    ----------
    train_sequences, test_sequences : int
        Simulated sequences; sequence ``s`` has K-Radar's weather ``s mod 7`` (normal, overcast,
        fog, rain, sleet, light snow, heavy snow), so 7 covers every condition. The test set is
        simulated with another seed (other scenes). Ignored with ``--data``.
    train_frames_per_sequence, test_frames_per_sequence : int
        Frames per simulated sequence (10 Hz).
    epochs, batch_size, lr : training (``edgeradar train``'s meaning).
    max_pillars : int
        Non-empty pillars a detector holds per frame.
    pillar_size_m : float
        BEV cell (and RTNH-style voxel) size; 0.8 m, twice the detectors' default, quarters the BEV
        grid (92 x 40 cells over the paper's ROI).
    reduced_widths : bool
        Train :data:`REDUCED_WIDTHS` instead of the paper's widths.
    bench_frames, bench_warmup : int
        Timed and untimed frames of the runtime benchmark giving FPS.
    """

    train_sequences: int = 7
    train_frames_per_sequence: int = 8
    test_sequences: int = 7
    test_frames_per_sequence: int = 4
    epochs: int = 6
    batch_size: int = 2
    lr: float = 3e-3
    max_pillars: int = 3000
    pillar_size_m: float = 0.8
    reduced_widths: bool = True
    bench_frames: int = DEFAULT_FRAMES
    bench_warmup: int = DEFAULT_WARMUP

    _constraints = {
        "train_sequences": Interval(1, 1000, integer=True), "train_frames_per_sequence": Interval(1, 10000, integer=True),
        "test_sequences": Interval(1, 1000, integer=True), "test_frames_per_sequence": Interval(1, 10000, integer=True),
        "epochs": Interval(1, 1000, integer=True), "batch_size": Interval(1, 256, integer=True), "lr": positive(),
        "max_pillars": Interval(1, 100000, integer=True), "pillar_size_m": positive(), "reduced_widths": Flag(),
        "bench_frames": Interval(1, 1000, integer=True), "bench_warmup": Interval(0, 100, integer=True),
    }


# --quick: the same rows at one seed, on fewer frames and epochs; under 10 minutes here per table
QUICK_SIZES = {
    "tensor": RunSizes(train_frames_per_sequence=2, test_frames_per_sequence=2, epochs=4, bench_frames=2),
    "points": RunSizes(train_frames_per_sequence=3, test_frames_per_sequence=2, epochs=4, bench_frames=2),
}
# the full run (three seeds); sized from the quick run's measured per-cell cost (docs/experiments.md) to finish in
# about 45 minutes here with the two tables running side by side
FULL_SIZES = {
    "tensor": RunSizes(train_frames_per_sequence=6, test_frames_per_sequence=4, epochs=8),
    "points": RunSizes(train_frames_per_sequence=10, test_frames_per_sequence=6, epochs=5),
}
FULL_SEEDS = 3
QUICK_SEEDS = 1
# how a cell's bundle is timed, not what it is: left out of the cell's hash, so changing them re-times the
# cell in its folder and trains nothing again
MEASUREMENT_FIELDS = ("bench_frames", "bench_warmup")
# the fields the hash held before MEASUREMENT_FIELDS left it (3a62f7d), frozen so that folders named then are
# found again whatever fields CellSpec gains later; and the benchmark sizes those versions ran by default
# (RunSizes' own, the full run's, the quick run's), at which an interrupted cell of theirs was named
LEGACY_HASH_FIELDS = ("table", "model", "preprocess", "seed", "train_data", "test_data", "data_fingerprint", "epochs",
                      "batch_size", "lr", "max_pillars", "pillar_size_m", "model_config_json", "bench_frames",
                      "bench_warmup", "measure")
EARLIER_BENCH_SIZES = ((5, 1), (3, 1), (2, 1))


def table_rows(table: str, models: list[str] | None = None,
               preprocess: list[str] | None = None) -> list[tuple[str, str]]:
    """The (model, preprocessing) rows of ``table``, optionally only those of the given models / methods."""
    if table not in TABLES:
        raise ConfigError(f"unknown experiment table {table!r}; expected one of {', '.join(TABLES)}")
    rows = [(m, p) for m, methods in TABLES[table] for p in methods]
    in_table = {m for m, _ in rows}
    for m in models or ():
        MODELS.get(m)  # an unknown name lists the known ones
        if m not in in_table:
            raise ConfigError(f"experiment {table}: model {m!r} is not in the paper's {table} table "
                              f"({', '.join(sorted(in_table))})")
    for p in preprocess or ():
        TABLE_METHODS[table].get(p)
    return [(m, p) for m, p in rows if (not models or m in models) and (not preprocess or p in preprocess)]


@dataclasses.dataclass(frozen=True)
class CellSpec:
    """One table cell: a (model, preprocessing) row at one seed, with everything its numbers depend on.

    ``measure``: this cell also exports, times and counts (see :mod:`.cells`).
    ``data_fingerprint`` identifies the training and test data (their cached preprocessing's names,
    which hash the files); ``model_config_json`` the detector widths (``"null"``: the paper's).
    """

    table: str
    model: str
    preprocess: str
    seed: int
    train_data: str
    test_data: str
    data_fingerprint: str
    epochs: int
    batch_size: int
    lr: float
    max_pillars: int
    pillar_size_m: float
    model_config_json: str
    bench_frames: int
    bench_warmup: int
    measure: bool = True  # export, FPS, params, MACs (one cell per row does it)

    @classmethod
    def build(cls, table: str, model: str, preprocess: str, seed: int, sizes: RunSizes, train_data, test_data,
              data_fingerprint: str, measure: bool = True) -> "CellSpec":
        widths = REDUCED_WIDTHS.get(model) if sizes.reduced_widths else None
        return cls(table, model, preprocess, int(seed), str(train_data), str(test_data), data_fingerprint,
                   sizes.epochs, sizes.batch_size, float(sizes.lr), sizes.max_pillars, float(sizes.pillar_size_m),
                   json.dumps(widths, sort_keys=True), sizes.bench_frames, sizes.bench_warmup, bool(measure))

    @property
    def model_config(self) -> dict | None:
        return json.loads(self.model_config_json)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def identity(self) -> dict:
        """What the cell's training, evaluation and bundle depend on: every field but :data:`MEASUREMENT_FIELDS`."""
        return {k: v for k, v in self.to_dict().items() if k not in MEASUREMENT_FIELDS}

    def config_hash(self) -> str:
        """16 hex digits of SHA-256 over :meth:`identity`, the edgeradar version and, past its first, the
        model's revision."""
        return self._hash(self.identity())

    def legacy_config_hash(self) -> str:
        """The hash cells were named by before the benchmark's sizes left it (every field), so that a
        folder made then is found again (:func:`~.cells.adopt_legacy_folder`)."""
        fields = self.to_dict()
        return self._hash({k: fields[k] for k in LEGACY_HASH_FIELDS})

    def _hash(self, fields: dict) -> str:
        fields = {**fields, "edgeradar_version": __version__}
        revision = MODELS.get(self.model).revision
        if revision != 1:
            fields["model_revision"] = revision
        blob = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def folder_prefix(self) -> str:
        return f"{self.table}-{self.model}-{self.preprocess}-seed{self.seed}-"

    def folder_name(self) -> str:
        return self.folder_prefix() + self.config_hash()

    def legacy_folder_name(self) -> str:
        """The name this cell's folder had while the benchmark's sizes were in the hash."""
        return self.folder_prefix() + self.legacy_config_hash()

    def __str__(self) -> str:
        return f"{self.model} + {self.preprocess}, seed {self.seed}"
