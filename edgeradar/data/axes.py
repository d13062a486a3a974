"""Bin axes of a 4D radar tensor and K-Radar's polar-to-Cartesian convention.

K-Radar stores the bin centres in ``info_arr.mat`` (``arrRange`` in metres,
``arrAzimuth`` and ``arrElevation`` in degrees) and ``arr_doppler.mat``
(``arr_doppler`` in m/s). The real files ship with edgeradar
(``edgeradar/data/resources``) and are the default for the full-size shape
(64, 256, 107, 37); any other shape needs its own axis files.

Sign convention (K-Radar, ``kradar.md`` section 1.1): MATLAB flips elevation
and uses ``az = atan(-y/x)``, so a stored bin ``(r_i, a_i, e_i)`` maps to::

    az = -arrAzimuth[a_i];  el = -arrElevation[e_i];  r = arrRange[r_i]
    x = r cos(el) cos(az);  y = r cos(el) sin(az);  z = r sin(el)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import scipy.io

from .._io import atomic_path
from ..errors import FormatError, InputError

RESOURCES = Path(__file__).resolve().parent / "resources"
INFO_ARR = "info_arr.mat"
ARR_DOPPLER = "arr_doppler.mat"
KRADAR_SHAPE = (64, 256, 107, 37)  # (Doppler, Range, Azimuth, Elevation) as loaded (DRAE)


@dataclasses.dataclass(frozen=True, eq=False)
class RadarAxes:
    """Bin centres of a DRAE tensor: Doppler (m/s), range (m), azimuth and elevation (deg).

    Angles are stored as K-Radar stores them (before the sign flip); use
    :meth:`cell_xyz` for Cartesian coordinates.
    """

    doppler_mps: np.ndarray
    range_m: np.ndarray
    azimuth_deg: np.ndarray
    elevation_deg: np.ndarray

    def __post_init__(self) -> None:
        for name in ("doppler_mps", "range_m", "azimuth_deg", "elevation_deg"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).ravel()
            if arr.size < 2 or not np.all(np.isfinite(arr)) or not np.all(np.diff(arr) > 0):
                raise InputError(f"RadarAxes.{name}: expected at least 2 finite, strictly increasing values, got {arr.size} values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """The DRAE tensor shape these axes describe."""
        return (self.doppler_mps.size, self.range_m.size, self.azimuth_deg.size, self.elevation_deg.size)

    @property
    def doppler_step_mps(self) -> float:
        return float(np.mean(np.diff(self.doppler_mps)))

    @property
    def doppler_span_mps(self) -> float:
        """Unambiguous Doppler span: number of bins times bin width (wrap-around period)."""
        return self.doppler_step_mps * self.doppler_mps.size

    def cell_xyz(self) -> np.ndarray:
        """Cartesian centres of every (range, azimuth, elevation) cell, shape ``(R, A, E, 3)``."""
        r = self.range_m[:, None, None]
        az = np.deg2rad(-self.azimuth_deg)[None, :, None]
        el = np.deg2rad(-self.elevation_deg)[None, None, :]
        x = r * np.cos(el) * np.cos(az)
        y = r * np.cos(el) * np.sin(az)
        z = r * np.sin(el) * np.ones_like(az)
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1)

    def equals(self, other: "RadarAxes") -> bool:
        return all(
            np.array_equal(getattr(self, n), getattr(other, n))
            for n in ("doppler_mps", "range_m", "azimuth_deg", "elevation_deg")
        )

    def check_shape(self, shape: tuple[int, ...], where: str, layout: str = "DRAE") -> None:
        """Raise a one-line error unless ``shape`` matches these axes in ``layout``."""
        d, r, a, e = self.shape
        expected = {"DRAE": (d, r, a, e), "RAE": (r, a, e), "CRAE": (2, r, a, e)}[layout]
        names = {
            "DRAE": "(doppler, range, azimuth, elevation)",
            "RAE": "(range, azimuth, elevation)",
            "CRAE": "(channel, range, azimuth, elevation)",
        }[layout]
        if tuple(shape) != expected:
            raise InputError(f"{where}: shape {tuple(shape)} does not match the bin axes; expected {expected} {names}")

    @classmethod
    def uniform(cls, shape: tuple[int, int, int, int]) -> "RadarAxes":
        """Axes with K-Radar's extents (0-118 m, +-53 deg, +-18 deg, -1.93..1.87 m/s) on ``shape`` bins.

        For the full-size shape use :func:`kradar_axes` (the real, irregular values).
        """
        d, r, a, e = shape
        real = kradar_axes()
        span = real.doppler_span_mps
        doppler = real.doppler_mps[0] + np.arange(d) * (span / d)
        rng = np.arange(r) * (real.range_m[-1] + real.range_m[1]) / r
        az = np.linspace(real.azimuth_deg[0], real.azimuth_deg[-1], a)
        el = np.linspace(real.elevation_deg[0], real.elevation_deg[-1], e)
        return cls(doppler, rng, az, el)


def _load_mat(path: Path, variables: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise FormatError(f"{path}: axis file not found")
    try:
        mat = scipy.io.loadmat(path)
    except Exception as exc:  # scipy raises several types for corrupt files
        raise FormatError(f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc})") from None
    out = {}
    for name in variables:
        if name not in mat:
            found = ", ".join(k for k in mat if not k.startswith("__")) or "none"
            raise FormatError(f"{path}: variable '{name}' missing; found {found}")
        out[name] = np.asarray(mat[name], dtype=np.float64).ravel()
    return out


def read_axes(folder: str | Path) -> RadarAxes:
    """Read ``info_arr.mat`` and ``arr_doppler.mat`` from ``folder``."""
    folder = Path(folder)
    info = _load_mat(folder / INFO_ARR, ("arrRange", "arrAzimuth", "arrElevation"))
    dop = _load_mat(folder / ARR_DOPPLER, ("arr_doppler",))
    try:
        return RadarAxes(dop["arr_doppler"], info["arrRange"], info["arrAzimuth"], info["arrElevation"])
    except InputError as exc:
        raise FormatError(f"{folder}: {exc}") from None


def kradar_axes() -> RadarAxes:
    """K-Radar's real bin axes (from the devkit's ``resources/`` files)."""
    return read_axes(RESOURCES)


def write_axes(folder: str | Path, axes: RadarAxes) -> None:
    """Write ``info_arr.mat`` and ``arr_doppler.mat`` (row vectors, as K-Radar's)."""
    folder = Path(folder)
    integer_angles = all(np.allclose(v, np.round(v)) for v in (axes.azimuth_deg, axes.elevation_deg))
    ang = (lambda v: np.round(v).astype(np.int16)) if integer_angles else (lambda v: v)
    with atomic_path(folder / INFO_ARR) as tmp:
        scipy.io.savemat(
            tmp,
            {"arrRange": axes.range_m[None, :], "arrAzimuth": ang(axes.azimuth_deg)[None, :],
             "arrElevation": ang(axes.elevation_deg)[None, :]},
        )
    with atomic_path(folder / ARR_DOPPLER) as tmp:
        scipy.io.savemat(tmp, {"arr_doppler": axes.doppler_mps[None, :]})


def axes_for(folder: str | Path | None, shape: tuple[int, ...] | None = None, where: str = "") -> RadarAxes:
    """The axes of a dataset: its own files if present, else K-Radar's (full-size shape only)."""
    if folder is not None and (Path(folder) / INFO_ARR).is_file():
        axes = read_axes(folder)
    else:
        axes = kradar_axes()
        if shape is not None and tuple(shape[-3:]) != KRADAR_SHAPE[1:]:
            raise FormatError(
                f"{where or folder}: no {INFO_ARR}/{ARR_DOPPLER} next to the data and shape {tuple(shape)} "
                f"is not K-Radar's {KRADAR_SHAPE}; write the axis files (the simulator does) or pass --axes DIR"
            )
    return axes
