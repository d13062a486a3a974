"""Preprocessing: one file per method, each with its config, numpy/scipy reference and torch module.

Tensor methods (a 4D radar tensor to points): :mod:`.p3dp`, :mod:`.percentile`, :mod:`.cfar`
(shared parts :mod:`.tensor_common`, :mod:`.doppler`; interface :mod:`.tensor_methods`).
Point methods (multi-frame point clouds): :mod:`.align`, :mod:`.doppdrive`, :mod:`.mfkde`
(interface :mod:`.point_methods`). Dataset runners: :mod:`.tensor_runner`, :mod:`.points_runner`.
"""

from .point_methods import POINT_METHODS, point_config, point_module, process_frames
from .tensor_methods import TENSOR_METHODS, extract_points, method_config, tensor_module
