"""View-of-Delft (VoD) radar frames, read only.

Layout of one VoD radar folder (the release's ``radar/training`` or the
devkit's ``example_set/radar/training``)::

    velodyne/NNNNN.bin   float32 x 7: x, y, z, RCS, v_r, v_r_compensated, time
    calib/NNNNN.txt      KITTI calib; line 6 ``Tr_velo_to_cam`` holds T_camera<-radar
    pose/NNNNN.json      three JSON lines: odomToCamera, mapToCamera, UTMToCamera
                         (each a row-major 4x4 T_world<-camera)
    label_2/NNNNN.txt    KITTI camera-frame boxes (release)   or
    label_2/NNNNN.json   devkit example-set JSON boxes

What the reader returns, in the **radar frame** (x forward, y left, z up):

- points ``(N, 5)`` x, y, z, rcs, v_r with ``v_r`` the *compensated* column
  (edgeradar's point format, :mod:`edgeradar.data.points`);
- pose ``T_odom<-radar = T_odom<-camera @ T_camera<-radar``;
- boxes x, y, z (centre), l, w, h, yaw. From KITTI text: the location is the
  box bottom centre in camera coordinates; centre = ``T_radar<-camera @ loc``
  raised by h/2; yaw follows the devkit's convention ``-(ry + pi/2)`` (the
  devkit's ``get_transformed_3d_label_corners``). From the example-set JSON:
  its centre is given as ``(x, -y, -z)`` of the radar frame and its quaternion
  yaw is negated; the test ``tests/data/test_vod.py`` checks that both forms of
  frame 00549 give the same boxes. VoD has no box velocities: they are NaN.
- time ``frame_number * 0.1`` s: VoD frame numbers count 10 Hz LiDAR frames.

Frames are grouped into sequences of consecutive frame numbers; a frame whose
predecessor is not in the folder starts a new sequence (the example set's
three frames are three sequences of one frame).
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import FormatError
from .kradar import Description
from .points import BoxLabels, check_rigid, read_points_bin

VOD_FRAME_PERIOD_S = 0.1


def _read_calib_matrix(path: Path, key: str = "Tr_velo_to_cam") -> np.ndarray:
    if not path.is_file():
        raise FormatError(f"{path}: calibration file not found")
    for line in path.read_text().splitlines():
        if line.startswith(key + ":"):
            vals = line.split(":", 1)[1].split()
            if len(vals) != 12:
                raise FormatError(f"{path}: {key} has {len(vals)} values; expected 12 (3x4)")
            mat = np.eye(4)
            mat[:3, :] = np.asarray([float(v) for v in vals]).reshape(3, 4)
            return mat
    raise FormatError(f"{path}: no '{key}:' line")


def _read_pose(path: Path) -> np.ndarray:
    if not path.is_file():
        raise FormatError(f"{path}: pose file not found")
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            raise FormatError(f"{path}:{lineno}: not a JSON object") from None
        if "odomToCamera" in obj:
            vals = np.asarray(obj["odomToCamera"], dtype=np.float64)
            if vals.size != 16:
                raise FormatError(f"{path}:{lineno}: odomToCamera has {vals.size} values; expected 16")
            pose = vals.reshape(4, 4)
            check_rigid(pose, f"{path}:{lineno}")
            return pose
    raise FormatError(f"{path}: no odomToCamera entry")


def _kitti_boxes(path: Path, t_radar_cam: np.ndarray) -> BoxLabels:
    classes, rows = [], []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 15:
            raise FormatError(f"{path}:{lineno}: KITTI label lines have 15 or 16 fields, got {len(parts)}")
        try:
            h, w, l, x, y, z, ry = (float(v) for v in parts[8:15])
        except ValueError:
            raise FormatError(f"{path}:{lineno}: non-numeric box value") from None
        bottom = t_radar_cam[:3, :3] @ np.array([x, y, z]) + t_radar_cam[:3, 3]
        yaw = -(ry + np.pi / 2)
        classes.append(parts[0])
        rows.append([bottom[0], bottom[1], bottom[2] + h / 2, l, w, h, yaw])
    boxes = np.asarray(rows, dtype=np.float64).reshape(-1, 7)
    boxes[:, 6] = (boxes[:, 6] + np.pi) % (2 * np.pi) - np.pi
    return BoxLabels(tuple(classes), boxes, np.full((len(rows), 2), np.nan))


def _json_boxes(path: Path) -> BoxLabels:
    try:
        items = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    classes, rows = [], []
    for i, item in enumerate(items):
        try:
            geo = item["geometry"]
            c, s, q = geo["center"], geo["size"], geo["quaternion"]
            yaw_q = np.arctan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))
            rows.append([c["x"], -c["y"], -c["z"], s["length"], s["width"], s["height"], -yaw_q])
            classes.append(item["className"])
        except (KeyError, TypeError):
            raise FormatError(f"{path}: object {i} lacks geometry.center/size/quaternion or className") from None
    return BoxLabels(tuple(classes), np.asarray(rows, dtype=np.float64).reshape(-1, 7),
                     np.full((len(rows), 2), np.nan))


class VodFrame:
    """One VoD radar frame, converted to edgeradar's conventions on access."""

    def __init__(self, sequence: "VodSequence", index: int, stem: str):
        self.sequence, self.index, self.stem = sequence, index, stem
        self.root = sequence.root

    @property
    def points_path(self) -> Path:
        return self.root / "velodyne" / f"{self.stem}.bin"

    def raw_points(self) -> np.ndarray:
        """``(N, 7)``: x, y, z, RCS, v_r, v_r_compensated, time, as stored."""
        return read_points_bin(self.points_path, columns=7)

    def points(self) -> np.ndarray:
        """``(N, 5)`` float32 in edgeradar's point format (compensated v_r)."""
        raw = self.raw_points()
        return np.ascontiguousarray(raw[:, [0, 1, 2, 3, 5]], dtype=np.float32)

    @cached_property
    def t_camera_radar(self) -> np.ndarray:
        mat = _read_calib_matrix(self.root / "calib" / f"{self.stem}.txt")
        check_rigid(mat, str(self.root / "calib" / f"{self.stem}.txt"))
        return mat

    @property
    def pose(self) -> np.ndarray:
        """``T_odom<-radar`` (4x4)."""
        return _read_pose(self.root / "pose" / f"{self.stem}.json") @ self.t_camera_radar

    @property
    def timestamp(self) -> float:
        return int(self.stem) * VOD_FRAME_PERIOD_S

    def labels(self) -> BoxLabels:
        txt = self.root / "label_2" / f"{self.stem}.txt"
        js = self.root / "label_2" / f"{self.stem}.json"
        if txt.is_file():
            return _kitti_boxes(txt, np.linalg.inv(self.t_camera_radar))
        if js.is_file():
            return _json_boxes(js)
        return BoxLabels.empty()


class VodSequence:
    """A run of consecutive VoD frame numbers."""

    def __init__(self, root: Path, stems: list[str]):
        self.root = root
        self.stems = stems
        self.name = f"vod_{stems[0]}"
        self.description = Description("urban", "day", "normal")
        self.weather = "normal"

    @property
    def frames(self) -> list[VodFrame]:
        return [VodFrame(self, i, s) for i, s in enumerate(self.stems)]

    @property
    def poses(self) -> np.ndarray:
        return np.stack([f.pose for f in self.frames])

    @property
    def timestamps(self) -> np.ndarray:
        return np.array([f.timestamp for f in self.frames])


def is_vod_folder(root: str | Path) -> bool:
    root = Path(root)
    return (root / "velodyne").is_dir() and (root / "calib").is_dir()


def vod_sequences(root: str | Path) -> list[VodSequence]:
    """Split a VoD radar folder into sequences of consecutive frame numbers."""
    root = Path(root)
    if not is_vod_folder(root):
        raise FormatError(f"{root}: not a View-of-Delft radar folder (needs velodyne/ and calib/)")
    stems = sorted(p.stem for p in (root / "velodyne").glob("*.bin"))
    if not stems:
        raise FormatError(f"{root / 'velodyne'}: no .bin frames")
    try:
        numbers = [int(s) for s in stems]
    except ValueError:
        raise FormatError(f"{root / 'velodyne'}: frame names must be numbers like 00549.bin") from None
    groups: list[list[str]] = []
    for stem, num in zip(stems, numbers):
        if groups and int(groups[-1][-1]) == num - 1:
            groups[-1].append(stem)
        else:
            groups.append([stem])
    return [VodSequence(root, g) for g in groups]
