"""One layer of M_ego's conv nets for several seeds at once: conv 3x3 (padding 1) then max-pool
3x3 stride 3 (padding 1), with each seed's own weights.

`conv_pool(x, weight, bias)`: x (S or 1, N, C, H, W), weight (S, O, C, 3, 3), bias (S, O) ->
(S, N, O, Hp, Wp). A leading 1 in x means every seed reads the same images (evaluation).

Two backends compute it:
- "c": a small C kernel (`_convpool.c`), compiled with the system C compiler on first use into
  the inon cache and loaded with ctypes. It is 2-4x faster than PyTorch's grouped convolution
  on this CPU for these small layers, and its backward visits only each pooling window's
  maximum (`benchmarks/bench_ego_step.py`).
- "torch": PyTorch's grouped conv2d and max_pool2d, for any device and dtype, and wherever no C
  compiler is found.

The backend is picked once per process: $INON_CONV_BACKEND ("c" or "torch") if set, else "c"
when it compiles and loads, else "torch" (with a warning). The two agree to float32 rounding;
results are bit-identical run to run within one backend. `conv_backend()` names the one in use
(experiments record it).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from torch import Tensor
from torch.nn import functional

from inon.data.cache import cache_dir

BACKENDS = ("c", "torch")
ENV_BACKEND = "INON_CONV_BACKEND"
_SOURCE = "_convpool.c"
_FLAGS = ("-O3", "-march=native", "-shared", "-fPIC", "-std=gnu11")


class ConvBackendError(RuntimeError):
    """The C kernel could not be built or loaded."""


def pooled_size(size: int) -> int:
    """max-pool kernel 3, stride 3, padding 1."""
    return (size - 1) // 3 + 1


def _cpu_signature() -> str:
    """What -march=native depends on: the CPU's model and instruction-set flags."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor()
    keep = [line for line in text.splitlines() if line.startswith(("model name", "flags"))]
    return "\n".join(sorted(set(keep)))


def _compile(source: Path, target: Path) -> None:
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise ConvBackendError("no C compiler found (set CC, or install gcc)")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as folder:
        built = Path(folder) / target.name
        errors = []
        # -march=native where the compiler takes it; plain -O3 otherwise (still vectorised)
        for flags in (_FLAGS, tuple(f for f in _FLAGS if f != "-march=native")):
            run = subprocess.run(
                [compiler, *flags, str(source), "-o", str(built), "-lm"],
                capture_output=True,
                text=True,
            )
            if run.returncode == 0:
                os.replace(built, target)  # atomic: another process may load it meanwhile
                return
            errors.append(run.stderr.strip()[-500:])
        raise ConvBackendError(f"{compiler} failed on {source}: {errors[-1]}")


@cache
def _library() -> Any:
    source = Path(str(resources.files("inon.models").joinpath(_SOURCE)))
    digest = hashlib.sha256(
        source.read_bytes()
        + repr(_FLAGS).encode()
        + platform.machine().encode()
        + _cpu_signature().encode()
    ).hexdigest()[:16]
    target = cache_dir() / "build" / f"inon-convpool-{digest}.so"
    if not target.is_file():
        _compile(source, target)
    try:
        lib = ctypes.CDLL(str(target))
    except OSError as error:
        raise ConvBackendError(f"cannot load {target}: {error}") from error
    pointer, i32, i64 = ctypes.c_void_p, ctypes.c_int, ctypes.c_int64
    lib.inon_convpool_forward.argtypes = [pointer, i64, pointer, pointer, *[i32] * 6]
    lib.inon_convpool_forward.argtypes += [pointer, pointer]
    lib.inon_convpool_backward.argtypes = [pointer, i64, pointer, pointer, pointer, *[i32] * 6]
    lib.inon_convpool_backward.argtypes += [pointer, pointer, pointer]
    lib.inon_convpool_forward.restype = lib.inon_convpool_backward.restype = i32
    return lib


@cache
def conv_backend() -> str:
    """The backend this process uses: "c" or "torch"."""
    wanted = os.environ.get(ENV_BACKEND, "").strip().lower()
    if wanted and wanted not in BACKENDS:
        raise ValueError(f"{ENV_BACKEND} must be one of {BACKENDS}, got {wanted!r}")
    if wanted == "torch":
        return "torch"
    try:
        _library()
    except (ConvBackendError, OSError) as error:
        if wanted == "c":
            raise
        warnings.warn(
            f"inon: using PyTorch for M_ego's convolutions (slower): {error}", stacklevel=2
        )
        return "torch"
    return "c"


def _pointer(tensor: Tensor | None) -> ctypes.c_void_p | None:
    return None if tensor is None else ctypes.c_void_p(tensor.data_ptr())


class _ConvPoolC(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:  # type: ignore[override]
        x, weight, bias = x.contiguous(), weight.contiguous(), bias.contiguous()
        seeds_x, n, channels, height, width = x.shape
        seeds, out_channels = weight.shape[:2]
        shape = (seeds, n, out_channels, pooled_size(height), pooled_size(width))
        out = torch.empty(shape, dtype=torch.float32)
        argmax = torch.empty(shape, dtype=torch.int8)
        stride = 0 if seeds_x == 1 else n * channels * height * width
        status = _library().inon_convpool_forward(
            _pointer(x), stride, _pointer(weight), _pointer(bias),
            seeds, n, channels, out_channels, height, width, _pointer(out), _pointer(argmax),
        )  # fmt: skip
        if status:
            raise MemoryError("inon conv kernel: out of memory")
        ctx.save_for_backward(x, weight, argmax)
        return out

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> tuple[Tensor | None, ...]:  # type: ignore[override]
        x, weight, argmax = ctx.saved_tensors
        need_x, need_w, need_b = ctx.needs_input_grad
        seeds_x, n, channels, height, width = x.shape
        seeds, out_channels = weight.shape[:2]
        grad = grad.contiguous()
        dw = torch.zeros_like(weight) if need_w else None
        db = torch.zeros(seeds, out_channels) if need_b else None
        dx = torch.empty(seeds, n, channels, height, width) if need_x else None
        stride = 0 if seeds_x == 1 else n * channels * height * width
        status = _library().inon_convpool_backward(
            _pointer(x), stride, _pointer(weight), _pointer(grad), _pointer(argmax),
            seeds, n, channels, out_channels, height, width,
            _pointer(dw), _pointer(db), _pointer(dx),
        )  # fmt: skip
        if status:
            raise MemoryError("inon conv kernel: out of memory")
        if dx is not None and seeds_x == 1 and seeds > 1:
            dx = dx.sum(0, keepdim=True)  # every seed read the same x
        return dx, dw, db


def _conv_pool_torch(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    seeds, out_channels = weight.shape[:2]
    if x.shape[0] == 1 and seeds > 1:
        x = x.expand(seeds, *x.shape[1:])
    n = x.shape[1]
    # the seeds side by side as channel groups; channels-last runs this CPU's max-pool ~7x
    # faster
    images = x.transpose(0, 1).reshape(n, -1, *x.shape[3:])
    images = images.contiguous(memory_format=torch.channels_last)
    y = functional.conv2d(images, weight.flatten(0, 1), bias.flatten(), padding=1, groups=seeds)
    y = functional.max_pool2d(y, kernel_size=3, stride=3, padding=1)
    return y.reshape(n, seeds, out_channels, *y.shape[2:]).transpose(0, 1)


def conv_pool(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """Conv 3x3 (padding 1) then max-pool 3x3/3 (padding 1) per seed; see the module doc."""
    if x.dim() != 5 or weight.dim() != 5 or bias.dim() != 2:
        raise ValueError(
            "conv_pool takes x (S, N, C, H, W), weight (S, O, C, 3, 3), bias (S, O); got "
            f"{tuple(x.shape)}, {tuple(weight.shape)}, {tuple(bias.shape)}"
        )
    if x.shape[0] not in (1, weight.shape[0]) or x.shape[2] != weight.shape[2]:
        raise ValueError(f"x {tuple(x.shape)} does not fit weight {tuple(weight.shape)}")
    native = all(t.device.type == "cpu" and t.dtype == torch.float32 for t in (x, weight, bias))
    if native and conv_backend() == "c":
        return _ConvPoolC.apply(x, weight, bias)
    return _conv_pool_torch(x, weight, bias)
