"""edgeradar: 4D-radar 3D object detection from paper to vehicle computer.

Stages, one subpackage each (as OpenPCDet splits a detector):

- :mod:`edgeradar.data`       readers and writers (K-Radar, point sequences, View-of-Delft)
- :mod:`edgeradar.sim`        the physically grounded 4D radar simulator
- :mod:`edgeradar.preprocess` P3DP, percentile, CA-CFAR, alignment, DoppDrive, MF-KDE
- :mod:`edgeradar.models`     pillar / voxel detectors
- :mod:`edgeradar.train`      training loop and checkpoints
- :mod:`edgeradar.eval`       BEV / 3D AP, NDS, per-weather results
- :mod:`edgeradar.profile`    parameter and MAC counts, ENS, screening
- :mod:`edgeradar.export`     torch to ONNX bundles (source in ``export/``)
"""

__version__ = "0.1.0"
