"""An experiment's data: simulated training and test sets, or the user's own split, preprocessed once.

Layout of an experiment folder (``--out``)::

    experiment.json   what this folder holds (table, data source): a rerun must match it
    data/train/ data/test/   simulated datasets (not with --data)
    points/           cached preprocessing, one folder per (dataset, method), shared by every model
    cells/<table>-<model>-<method>-seed<S>-<hash>/   one finished or interrupted cell
    rows.json, table.md   the result, written when every cell is done

``--data DIR`` reads ``DIR/train`` and ``DIR/test``: K-Radar-layout datasets for the tensor
table, edgeradar point datasets (or View-of-Delft folders) for the point table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..data import is_kradar_dataset
from ..errors import FormatError
from ..train.data import preprocess_spec, preprocessed_dir
from .spec import RunSizes

SPLITS = ("train", "test")
DATA_FOLDER = "data"
POINTS_CACHE = "points"
TRAIN_DATA_SEED = 0  # the data is fixed; the experiment's seeds vary the training (initialisation, order, flips)
TEST_DATA_SEED = 1   # other scenes than the training set's
TABLE_DATA = {"tensor": "a K-Radar-layout tensor dataset (<seq>/info_label/, rdr_polar_3d/ or radar_tesseract/)",
              "points": "an edgeradar point dataset (<seq>/radar/*.bin, poses.txt) or a View-of-Delft folder"}


def user_splits(data_dir: str | Path, table: str) -> tuple[Path, Path]:
    """``DIR/train`` and ``DIR/test`` of the user's data, each checked to be the table's kind."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise FormatError(f"{data_dir}: --data folder not found")
    splits = [data_dir / split for split in SPLITS]
    for split, path in zip(SPLITS, splits):  # both present before either is read
        if not path.is_dir():
            raise FormatError(f"{data_dir}: no {split}/ folder; --data expects {data_dir}/train and {data_dir}/test, "
                              f"each {TABLE_DATA[table]}")
    for path in splits:
        if is_kradar_dataset(path) != (table == "tensor"):
            raise FormatError(f"{path}: the {table} experiment needs {TABLE_DATA[table]}; this is "
                              f"{'a K-Radar tensor dataset' if is_kradar_dataset(path) else 'not one'}")
    return splits[0], splits[1]


def simulated_splits(out: Path, table: str, sizes: RunSizes, progress: Callable[..., None] | None = None
                     ) -> tuple[Path, Path]:
    """Simulate the training and test sets under ``out/data`` (kept: a rerun reads them back)."""
    from ..sim import simulate_points_dataset, simulate_tensor_dataset

    folder = out / DATA_FOLDER
    plan = {"train": (sizes.train_sequences, sizes.train_frames_per_sequence, TRAIN_DATA_SEED),
            "test": (sizes.test_sequences, sizes.test_frames_per_sequence, TEST_DATA_SEED)}
    for split, (sequences, frames, seed) in plan.items():
        path = folder / split
        if (path / "manifest.json").is_file():
            continue
        if progress:
            progress(0, now=f"simulating the {split} set ({sequences} x {frames} frames)")
        if table == "tensor":  # the Doppler-reduced cubes train and evaluate; FPS runs the full 4D tensor
            simulate_tensor_dataset(path, sequences, frames, seed, write_tensors=False, force=True)
        else:
            simulate_points_dataset(path, sequences, frames, seed, force=True)
    return folder / "train", folder / "test"


def data_fingerprints(train: Path, test: Path, methods: list[str], out: Path,
                      progress: Callable[..., None] | None = None) -> dict[str, str]:
    """Preprocess both splits once per method (cached under ``out/points``); method -> their cache names.

    The names hash the files and the method's parameters, so they identify the data of a cell.
    """
    fingerprints = {}
    for method in methods:
        spec = preprocess_spec(method)
        names = []
        for split, path in zip(SPLITS, (train, test)):
            if progress:
                progress(0, now=f"preprocessing the {split} set with {method} (once, shared by every model)")
            names.append(preprocessed_dir(path, spec, out / POINTS_CACHE).name)
        fingerprints[method] = "/".join(names)
    return fingerprints
