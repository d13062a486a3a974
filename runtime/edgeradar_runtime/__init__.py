"""edgeradar runtime: run exported edgeradar bundles with numpy + onnxruntime.

This package never imports torch or the training-side ``edgeradar`` package;
``tests/runtime/test_isolation.py`` checks that in a fresh interpreter. The
training side imports *from* here (box geometry, decoding, NMS, frame packing), so both
sides share one implementation of everything that runs on the vehicle.

- :class:`Pipeline` (:mod:`.pipeline`): open a bundle, run tensors or point frames
- :mod:`.boxes`: rotated BEV / 3-D IoU;  :mod:`.postprocess`: anchors, decoding, NMS
- :mod:`.frames`: the multi-frame history and the padded graph inputs
"""

__version__ = "0.1.0"

from .errors import BundleError, RuntimeInputError
from .pipeline import Detections, Pipeline, read_manifest
