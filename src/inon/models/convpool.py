"""One layer of M_ego's conv nets for several seeds at once: conv 3x3 (padding 1) then max-pool
3x3 stride 3 (padding 1), with each seed's own weights.

`conv_pool(x, weight, bias)`: x (S or 1, N, C, H, W), weight (S, O, C, 3, 3), bias (S, O) ->
(S, N, O, Hp, Wp). A leading 1 in x means every seed reads the same images (evaluation).

Two backends compute it:
- "c": a small C kernel (`_convpool.c`), compiled with the system C compiler on first use into
  the inon cache (build/inon-convpool-*.so, with the sha256 of what was built recorded beside
  it in *.so.sha256) and loaded with ctypes. Only bytes whose hash is the recorded one are
  loaded (from memory, not by path, so the file cannot change in between), and the record is
  trusted only when this user owns it and no one else may write it; a truncated, corrupt or
  replaced library is rebuilt, so a cache writable by others cannot make inon run their code.
  It is 2-4x faster than PyTorch's grouped convolution on this CPU for these small layers,
  and its backward visits only each pooling window's maximum (`benchmarks/bench_ego_step.py`).
- "torch": PyTorch's grouped conv2d and max_pool2d, for any device and dtype, and wherever no C
  compiler is found.

The backend is picked once per process: $INON_CONV_BACKEND ("c" or "torch") if set, else "c"
when it compiles and loads, else "torch" (with a warning). The two agree to float32 rounding;
results are bit-identical run to run within one backend. `conv_backend()` names the one in use
(experiments record it).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import platform
import shutil
import stat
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


def _sidecar(target: Path) -> Path:
    """Where inon records the sha256 of the library it built."""
    return target.with_name(target.name + ".sha256")


def _write_sidecar(target: Path, digest: str) -> None:
    """The record, written atomically with mode 0644 whatever the umask (see `_recorded_digest`)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(digest + "\n")
            handle.flush()
            os.fchmod(handle.fileno(), 0o644)
            os.fsync(handle.fileno())
        os.replace(tmp, _sidecar(target))
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _read_regular(path: Path) -> tuple[bytes, os.stat_result] | None:
    """A regular file's bytes and status, read through one descriptor (no symlink followed)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    with os.fdopen(fd, "rb") as handle:
        status = os.fstat(handle.fileno())
        if not stat.S_ISREG(status.st_mode):
            return None
        return handle.read(), status


def _recorded_digest(target: Path) -> str | None:
    """The sha256 inon recorded when it built `target`, if the record can be trusted: a
    regular file owned by this user that no one else may write."""
    read = _read_regular(_sidecar(target))
    if read is None:
        return None
    data, status = read
    if status.st_uid != os.getuid() or status.st_mode & 0o022:
        return None
    digest = data.decode("ascii", errors="replace").strip()
    return digest if len(digest) == 64 and all(c in "0123456789abcdef" for c in digest) else None


def _verified_image(target: Path) -> bytes | None:
    """The library's bytes when their sha256 is the recorded one; None when the library or its
    record is missing, truncated, changed, or not trustworthy (then inon rebuilds it)."""
    recorded = _recorded_digest(target)
    read = _read_regular(target)
    if recorded is None or read is None:
        return None
    data = read[0]
    return data if hashlib.sha256(data).hexdigest() == recorded else None


def _compile(source: Path, target: Path) -> bytes:
    """Build the library into `target` (atomically), record its sha256; return its bytes."""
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
                data = built.read_bytes()
                # the record first, then the library: a process loading meanwhile finds the
                # two disagree and rebuilds; it never loads bytes that were not recorded
                _write_sidecar(target, hashlib.sha256(data).hexdigest())
                os.replace(built, target)
                return data
            errors.append(run.stderr.strip()[-500:])
        raise ConvBackendError(f"{compiler} failed on {source}: {errors[-1]}")


def _dlopen(image: bytes, target: Path) -> Any:
    """Load exactly these bytes (those whose hash was checked), not whatever `target` holds
    by the time the loader opens it: from an anonymous memory file, else a private copy."""
    if hasattr(os, "memfd_create") and Path("/proc/self/fd").is_dir():
        fd = os.memfd_create("inon-convpool")
        try:
            os.write(fd, image)
            return ctypes.CDLL(f"/proc/self/fd/{fd}")
        finally:
            os.close(fd)
    with tempfile.TemporaryDirectory(prefix="inon-convpool-") as folder:  # mode 0700
        private = Path(folder) / target.name
        private.write_bytes(image)
        return ctypes.CDLL(str(private))


def _source() -> Path:
    return Path(str(resources.files("inon.models").joinpath(_SOURCE)))


def library_path() -> Path:
    """Where the compiled kernel lives in the cache: named by a hash of its source, the flags,
    and the CPU it was built for."""
    digest = hashlib.sha256(
        _source().read_bytes()
        + repr(_FLAGS).encode()
        + platform.machine().encode()
        + _cpu_signature().encode()
    ).hexdigest()[:16]
    return cache_dir() / "build" / f"inon-convpool-{digest}.so"


@cache
def _library() -> Any:
    source, target = _source(), library_path()
    # a library is loaded only when its bytes are those inon recorded building; a truncated,
    # corrupt or replaced one (or one with no trustworthy record) is rebuilt
    image = _verified_image(target)
    if image is None:
        image = _compile(source, target)
    try:
        lib = _dlopen(image, target)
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
    def forward(ctx: Any, x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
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
    def backward(ctx: Any, grad: Tensor) -> tuple[Tensor | None, ...]:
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
