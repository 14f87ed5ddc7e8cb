"""A PyTorch module as an ONNX Runtime session on one CPU thread, made in memory.

Inference of our small networks on CPU is dominated by per-operator overhead and small
convolutions, where ONNX Runtime's kernels (with its graph optimisations: convolution fusions,
constant folding) are 2-4x faster than eager PyTorch on one core
(`results/objectnav/segmenter_speed.json`, `results/objectnav/policy_runtime/`). The export
traces the module for the shapes and dtypes of the example inputs, so one session serves one
input signature; the weights are baked in (a module whose weights change needs a new session).
Outputs come back as CPU tensors, within about 1e-5 of the eager ones rather than bit for bit.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn


def onnxruntime_module() -> Any:
    """The `onnxruntime` package, or RuntimeError (one line) naming the packages it needs."""
    try:
        import onnxruntime
    except ImportError as exc:  # an install without the package
        raise RuntimeError("runtime onnxruntime needs the onnxruntime and onnx packages") from exc
    return onnxruntime


class OnnxSession:
    """`module` exported for `args` (a tuple of CPU tensors, named `input_names`) and run by an
    ONNX Runtime session on one thread (intra- and inter-op: beside a simulator, the machine's
    other core is its). Called with tensors of the same shapes and dtypes, it returns the
    outputs named `output_names` as a tuple of tensors."""

    def __init__(
        self,
        module: nn.Module,
        args: tuple[torch.Tensor, ...],
        input_names: Sequence[str],
        output_names: Sequence[str],
    ) -> None:
        onnxruntime = onnxruntime_module()
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        buffer = io.BytesIO()
        with torch.no_grad(), warnings.catch_warnings():
            # shape checks in `forward` hold for these shapes: the trace may fix them
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            # the GRU's batch-size caveat: its initial state is an input here, as it advises
            warnings.filterwarnings("ignore", "Exporting a model to ONNX with a batch_size")
            # the TorchScript exporter writes to a file object too (its stub names paths only)
            torch.onnx.export(
                module, args, buffer,  # type: ignore[arg-type]
                input_names=list(self.input_names), output_names=list(self.output_names),
                dynamo=False,
            )  # fmt: skip
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.log_severity_level = 3  # errors only
        self.session = onnxruntime.InferenceSession(
            buffer.getvalue(), options, providers=["CPUExecutionProvider"]
        )

    def __call__(self, *args: torch.Tensor) -> tuple[torch.Tensor, ...]:
        feeds = {
            name: np.ascontiguousarray(arg.detach().numpy())
            for name, arg in zip(self.input_names, args, strict=True)
        }
        outputs = self.session.run(list(self.output_names), feeds)
        return tuple(torch.from_numpy(np.asarray(out)) for out in outputs)
