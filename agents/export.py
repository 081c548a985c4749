"""Export a torch policy so that ``lsdiff-bench`` plays it (``torchscript:PATH`` and
``onnx:PATH``, :mod:`agents.loaders`): the contract is a raw observation batch ``(n, 23)``
(float32) in, actions ``(n, 1)`` in [-1, 1] out, with any normalisation inside the module.
The training examples (``examples/cleanrl_ppo.py``, ``examples/rllib_ppo.py``) write their
policies with :func:`export_policy`.
"""

from __future__ import annotations

import argparse
import inspect
import warnings
from pathlib import Path
from typing import Any

#: the file suffixes :func:`export_policy` writes, each picking its format
EXPORT_SUFFIXES = (".pt", ".onnx")


def export_path(text: str) -> Path:
    """An ``--export`` argument: a path whose suffix picks the format (argparse type)."""
    path = Path(text)
    if path.suffix not in EXPORT_SUFFIXES:
        raise argparse.ArgumentTypeError(f"--export {text}: the suffix picks the format, "
                                         f"expected .pt (TorchScript) or .onnx")
    return path


def export_policy(policy: Any, path: Path, n_obs: int, output_name: str = "action") -> None:
    """Write ``policy`` (a ``torch.nn.Module``, observation batch in, action batch out) as
    TorchScript (``.pt``, traced) or ONNX (``.onnx``, the TorchScript-based exporter with a
    dynamic batch axis, input ``obs`` and output ``output_name``; needs the ``onnx``
    package), by ``path``'s suffix."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.zeros(4, n_obs)
    if path.suffix == ".pt":
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # torch 2.13 deprecates TorchScript
            torch.jit.trace(policy, dummy, check_trace=False).save(str(path))
        return
    if path.suffix != ".onnx":
        raise ValueError(f"export {path}: expected a .pt (TorchScript) or .onnx file")
    try:
        import onnx  # noqa: F401
    except ImportError as err:
        raise ImportError(f"export {path}: ONNX needs the onnx package ({err}): "
                          f"pip install -e \".[onnx]\", or export .pt (TorchScript)") from err
    kwargs: dict[str, Any] = {"input_names": ["obs"], "output_names": [output_name],
                              "dynamic_axes": {"obs": {0: "batch"}, output_name: {0: "batch"}}}
    if "dynamo" in inspect.signature(torch.onnx.export).parameters:
        kwargs["dynamo"] = False  # the TorchScript-based exporter: needs only onnx
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(policy, (dummy,), str(path), **kwargs)
