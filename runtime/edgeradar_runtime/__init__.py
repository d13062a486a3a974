"""edgeradar runtime: run exported edgeradar bundles with numpy + onnxruntime.

This package never imports torch or the training-side ``edgeradar`` package;
``tests/runtime/test_isolation.py`` checks that in a fresh interpreter. The
training side imports *from* here (box geometry, decoding, NMS), so both sides
share one implementation of everything that runs on the vehicle.
"""

__version__ = "0.1.0"
