"""Torch to ONNX (installed as ``edgeradar.export``; source in ``export/`` at the repository root).

- :mod:`.onnx_export`  export one module to an ONNX file (either exporter), checked
- :mod:`.bundle`       ``edgeradar export model.pt``: preprocess.onnx + model.onnx + manifest.json
- :mod:`.parity`       torch-vs-onnxruntime comparisons with stated tolerances
- :mod:`.fp16`         half-precision weights
- :mod:`.precision`    ``--precision fp32|fp16|int8``: the detector graph in float16 or static int8
- :mod:`.calibration`  int8 calibration frames from the checkpoint's training set
"""

from .onnx_export import DEFAULT_OPSET, EXPORTERS, PREFERRED_EXPORTER, ExportError, export_module, onnx_session
