"""Readers and writers, one module per format (formats know no algorithms).

- :mod:`.axes`    bin axes (``info_arr.mat``, ``arr_doppler.mat``) and K-Radar's sign convention
- :mod:`.kradar`  K-Radar tensors, cubes, labels, calibration, conditions
- :mod:`.points`  edgeradar's point-cloud sequences (Dual-Radar style, with poses)
- :mod:`.vod`     View-of-Delft radar frames (read only)
"""

from pathlib import Path

from ..errors import FormatError
from .axes import RadarAxes, axes_for, kradar_axes, read_axes, write_axes
from .kradar import (
    ADVERSE_WEATHERS, WEATHERS, Description, KRadarDataset, KRadarLabel, KRadarObject,
    is_kradar_dataset, read_description, read_label, read_polar_cube, read_tesseract,
    write_description, write_label, write_polar_cube, write_tesseract,
)
from .points import (
    BoxLabels, PointSequence, is_point_dataset, point_sequences, read_box_labels, read_points_bin,
    read_poses, read_timestamps, write_box_labels, write_points_bin, write_poses, write_timestamps,
)
from .vod import is_vod_folder, vod_sequences


def open_point_sequences(root):
    """Point sequences of an edgeradar point dataset or a View-of-Delft radar folder."""
    root = Path(root)
    if is_vod_folder(root):
        return vod_sequences(root)
    if is_point_dataset(root):
        return point_sequences(root)
    raise FormatError(
        f"{root}: neither an edgeradar point dataset (<seq>/radar/*.bin + poses.txt) "
        f"nor a View-of-Delft radar folder (velodyne/ + calib/)"
    )
