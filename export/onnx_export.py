"""Export one torch module to ONNX and open it in onnxruntime.

Both of torch 2.13's exporters are supported: ``dynamo`` (``torch.export``-based, the
default in torch >= 2.9, needs onnxscript) and ``torchscript`` (the legacy tracer,
deprecated). Every file written here passes ``onnx.checker.check_model(full_check=True)``
and is written to a temporary name first, so no half-written graph is left behind.
"""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from pathlib import Path
from typing import Sequence

import onnx
import torch

from edgeradar._io import atomic_path
from edgeradar.errors import EdgeRadarError

DEFAULT_OPSET = 18
EXPORTERS = ("dynamo", "torchscript")
# Which exporter each kind of graph uses, by measurement (docs/export.md). Preprocessing
# graphs: both exporters pass parity; the legacy exporter's point graph runs ~25 % faster
# in onnxruntime (5.4 vs 7.0 ms for MF-KDE at 5 x 1,000 points), dynamo's tensor graph is
# as fast as the legacy one. Detector graphs: only the dynamo exporter's graph matches torch
# (the legacy tracer's pillarization graph differs by up to ~1 on the head logits).
PREFERRED_EXPORTER = {"tensor": "dynamo", "points": "torchscript", "model": "dynamo"}


class ExportError(EdgeRadarError):
    """The module could not be exported (or checked) at the requested opset."""


class ParityError(ExportError):
    """The exported graphs do not reproduce the torch modules within tolerance."""


@contextlib.contextmanager
def _quiet_exporter():
    """Silence the exporters' progress prints and deprecation chatter (errors still raise)."""
    loggers = [logging.getLogger(n) for n in ("torch.onnx", "torch.onnx._internal.exporter._registration",
                                              "torch._dynamo", "torch.export")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        for lg, lvl in zip(loggers, levels):
            lg.setLevel(lvl)


def export_module(module: torch.nn.Module, example_inputs: tuple, path: str | Path, *,
                  input_names: Sequence[str], output_names: Sequence[str],
                  dynamic_axes: dict[str, dict[int, str]] | None = None, opset: int = DEFAULT_OPSET,
                  exporter: str = "dynamo") -> Path:
    """Export ``module(*example_inputs)`` to ``path``; returns the path.

    ``dynamic_axes`` maps input names to ``{axis: name}`` (for the dynamo exporter they
    become ``torch.export.Dim`` s of the forward arguments, which the inputs must be named
    after).
    """
    if exporter not in EXPORTERS:
        raise ExportError(f"exporter: expected one of {', '.join(EXPORTERS)}, got {exporter!r}")
    path = Path(path)
    module = module.eval()
    with atomic_path(path) as tmp:
        try:
            with _quiet_exporter(), torch.inference_mode(False), torch.no_grad():
                if exporter == "dynamo":
                    dynamic_shapes = None
                    if dynamic_axes:
                        dims: dict[str, torch.export.Dim] = {}
                        dynamic_shapes = {
                            name: {ax: dims.setdefault(label, torch.export.Dim(label)) for ax, label in axes.items()}
                            for name, axes in dynamic_axes.items()
                        }
                    program = torch.onnx.export(module, example_inputs, input_names=list(input_names),
                                                output_names=list(output_names), opset_version=opset, dynamo=True,
                                                dynamic_shapes=dynamic_shapes, optimize=True, verbose=False)
                    program.save(str(tmp))
                else:
                    torch.onnx.export(module, example_inputs, str(tmp), input_names=list(input_names),
                                      output_names=list(output_names), opset_version=opset, dynamo=False,
                                      dynamic_axes=dynamic_axes, do_constant_folding=True)
        except EdgeRadarError:
            raise
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ExportError(f"export of {type(module).__name__} at opset {opset} with the {exporter} exporter "
                              f"failed: {first[:300]}") from None
        written = {o.domain: o.version for o in onnx.load(str(tmp), load_external_data=False).opset_import}
        if written.get("", written.get("ai.onnx")) != opset:
            raise ExportError(f"export of {type(module).__name__}: its ops cannot be written at opset {opset} "
                              f"(the {exporter} exporter produced opset {written.get('', written.get('ai.onnx'))}); "
                              f"use --opset 18 or newer")
        try:
            onnx.checker.check_model(str(tmp), full_check=True)
        except Exception as exc:
            raise ExportError(f"{path}: onnx.checker rejected the exported graph: {str(exc).splitlines()[0][:300]}") from None
    return path


def onnx_session(path: str | Path, threads: int | None = None):
    """An onnxruntime CPU session for ``path`` with the runtime's options
    (:func:`edgeradar_runtime.session_options`: all graph optimisations, no spin-waiting).

    Spinning is off: after a run, onnxruntime's intra-op threads otherwise spin for a while
    and take the cores from whatever runs next (another session, numpy), which on a 2-core
    machine made the first graph timed after a numpy pass look ~30 % faster than the same
    graph timed after another graph.
    """
    import onnxruntime as ort
    from edgeradar_runtime import session_options

    return ort.InferenceSession(str(path), session_options(threads), providers=["CPUExecutionProvider"])
