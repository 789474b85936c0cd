"""The C conv + max-pool kernel against PyTorch's conv2d + max_pool2d (and the backend choice)."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch
from torch.nn import functional

from inon.models.convpool import (
    _conv_pool_torch,
    _library,
    _verified_image,
    conv_backend,
    conv_pool,
    library_path,
    pooled_size,
)

pytestmark = pytest.mark.skipif(conv_backend() != "c", reason="no C compiler: torch backend only")


def _reference(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """Each seed on its own, in float64: the exact answer up to float32 input rounding."""
    outs = []
    for s in range(weight.shape[0]):
        images = (x[0] if x.shape[0] == 1 else x[s]).double()
        y = functional.conv2d(images, weight[s].double(), bias[s].double(), padding=1)
        outs.append(functional.max_pool2d(y, kernel_size=3, stride=3, padding=1))
    return torch.stack(outs)


SHAPES = [
    # seeds of x, seeds, n, C, O, H, W: the paper's three layers of each branch, and odd ones
    (10, 10, 8, 4, 8, 48, 64),
    (10, 10, 8, 8, 16, 16, 22),
    (10, 10, 8, 16, 32, 6, 8),
    (3, 3, 5, 1, 2, 48, 64),
    (2, 2, 3, 3, 5, 7, 11),  # 5 channels: blocks of 4 and 1; sizes not multiples of 3
    (1, 4, 6, 4, 8, 48, 64),  # one x read by every seed (evaluation)
    (1, 1, 2, 2, 3, 2, 2),  # tinier than one pooling window's stride
]


@pytest.mark.parametrize(("sx", "seeds", "n", "c", "o", "h", "w"), SHAPES)
def test_forward_and_gradients_match_float64(
    sx: int, seeds: int, n: int, c: int, o: int, h: int, w: int
) -> None:
    generator = torch.Generator().manual_seed(sx * 1000 + h * 10 + w)
    x = torch.randn(sx, n, c, h, w, generator=generator).requires_grad_(True)
    weight = (torch.randn(seeds, o, c, 3, 3, generator=generator) * 0.3).requires_grad_(True)
    bias = (torch.randn(seeds, o, generator=generator) * 0.1).requires_grad_(True)
    out = conv_pool(x, weight, bias)
    assert out.shape == (seeds, n, o, pooled_size(h), pooled_size(w))
    expected = _reference(x.detach(), weight.detach(), bias.detach())
    torch.testing.assert_close(out.double(), expected, atol=1e-5, rtol=1e-5)

    grad = torch.relu(torch.randn(out.shape, generator=generator))  # ReLU zeroes about half
    out.backward(grad)
    x64 = x.detach().double().requires_grad_(True)
    w64 = weight.detach().double().requires_grad_(True)
    b64 = bias.detach().double().requires_grad_(True)
    _reference(x64, w64, b64).backward(grad.double())
    for name, ours, exact in (("x", x, x64), ("weight", weight, w64), ("bias", bias, b64)):
        assert ours.grad is not None and exact.grad is not None
        torch.testing.assert_close(ours.grad.double(), exact.grad, atol=1e-4, rtol=1e-4, msg=name)


def test_ties_pick_the_first_maximum_like_max_pool2d() -> None:
    """A constant image makes every window a tie: the gradient goes to the first position of
    each window (row-major), exactly where PyTorch's max_pool2d sends it."""
    x = torch.ones(1, 2, 1, 9, 10)
    weight = torch.ones(1, 1, 1, 3, 3).requires_grad_(True)
    bias = torch.zeros(1, 1).requires_grad_(True)
    x_ours = x.clone().requires_grad_(True)
    x_torch = x.clone().requires_grad_(True)
    ours = conv_pool(x_ours, weight, bias)
    reference = _conv_pool_torch(x_torch, weight, bias)
    torch.testing.assert_close(ours, reference)
    grad = torch.arange(ours.numel(), dtype=torch.float32).reshape(ours.shape)
    ours.backward(grad)
    assert x_ours.grad is not None
    assert weight.grad is not None
    weight_grad = weight.grad.clone()
    weight.grad = None
    reference.backward(grad)
    torch.testing.assert_close(x_ours.grad, x_torch.grad)
    torch.testing.assert_close(weight_grad, weight.grad)


def test_no_gradient_is_computed_for_inputs_that_do_not_need_one() -> None:
    x = torch.randn(2, 3, 4, 12, 12)
    weight = torch.randn(2, 8, 4, 3, 3, requires_grad=True)
    bias = torch.randn(2, 8)  # constant
    conv_pool(x, weight, bias).sum().backward()
    assert weight.grad is not None and x.grad is None and bias.grad is None


def test_shapes_that_do_not_fit_are_refused() -> None:
    with pytest.raises(ValueError, match="does not fit"):
        conv_pool(torch.zeros(3, 1, 4, 8, 8), torch.zeros(2, 8, 4, 3, 3), torch.zeros(2, 8))
    with pytest.raises(ValueError, match="takes x"):
        conv_pool(torch.zeros(1, 4, 8, 8), torch.zeros(2, 8, 4, 3, 3), torch.zeros(2, 8))


def _backend_in_subprocess(env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    code = "from inon.models.convpool import conv_backend; print(conv_backend())"
    return subprocess.run(
        [sys.executable, "-W", "always", "-c", code],
        capture_output=True,
        text=True,
        env=os.environ | env,
        timeout=120,
    )


def test_backend_can_be_forced_to_torch() -> None:
    run = _backend_in_subprocess({"INON_CONV_BACKEND": "torch"})
    assert run.returncode == 0 and run.stdout.strip() == "torch"


def test_without_a_compiler_it_falls_back_to_torch_with_a_warning(tmp_path: Path) -> None:
    # an empty cache (nothing compiled yet) and a "compiler" that always fails
    env = {"INON_CACHE": str(tmp_path), "CC": "/bin/false"}
    run = _backend_in_subprocess(env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "torch"
    assert "using PyTorch for M_ego's convolutions" in run.stderr
    forced = _backend_in_subprocess(env | {"INON_CONV_BACKEND": "c"})
    assert forced.returncode != 0 and "failed" in forced.stderr


def test_an_unknown_backend_name_is_an_error() -> None:
    run = _backend_in_subprocess({"INON_CONV_BACKEND": "cuda"})
    assert run.returncode != 0 and "INON_CONV_BACKEND must be one of" in run.stderr


# The compiled-kernel cache: only the bytes inon built (their sha256 recorded beside them) load.

_EVIL_C = """
#include <stdio.h>
#include <stdlib.h>
__attribute__((constructor)) static void planted(void) {
    FILE *f = fopen(getenv("INON_TEST_MARKER"), "w");
    if (f) { fputs("ran", f); fclose(f); }
}
int inon_convpool_forward(void) { return 0; }
int inon_convpool_backward(void) { return 0; }
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The kernel as inon builds it into an empty cache (compiled once for these tests)."""
    cache = tmp_path_factory.mktemp("built-cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("INON_CACHE", str(cache))
        _library.cache_clear()
        _library()
        target = library_path()
    _library.cache_clear()
    return target


@pytest.fixture
def cache_with_kernel(
    built: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> Iterator[Path]:
    """A cache holding the built kernel and its record; `_library()` looks it up anew."""
    monkeypatch.setenv("INON_CACHE", str(tmp_path / "cache"))
    target = library_path()
    target.parent.mkdir(parents=True)
    for name in (built.name, built.name + ".sha256"):
        shutil.copy2(built.parent / name, target.parent / name)
    _library.cache_clear()
    yield target
    _library.cache_clear()


def _check_kernel_works() -> None:
    x, weight, bias = torch.randn(1, 2, 3, 7, 7), torch.randn(2, 4, 3, 3, 3), torch.randn(2, 4)
    torch.testing.assert_close(conv_pool(x, weight, bias), _conv_pool_torch(x, weight, bias))


def _record(target: Path) -> Path:
    return target.with_name(target.name + ".sha256")


def test_the_built_library_is_recorded_by_its_hash(built: Path) -> None:
    assert _record(built).read_text().strip() == hashlib.sha256(built.read_bytes()).hexdigest()
    assert _record(built).stat().st_mode & 0o777 == 0o644  # whatever the umask


def test_a_recorded_library_is_loaded_as_is(cache_with_kernel: Path) -> None:
    before = cache_with_kernel.stat().st_mtime_ns
    _library()
    assert cache_with_kernel.stat().st_mtime_ns == before  # not rebuilt
    _check_kernel_works()


def test_a_truncated_library_is_rebuilt_not_given_up_on(cache_with_kernel: Path) -> None:
    good = cache_with_kernel.read_bytes()
    cache_with_kernel.write_bytes(good[: len(good) // 3])  # a crash or a full disk mid-write
    _library()  # before, dlopen failed and every run fell back to PyTorch for good
    assert hashlib.sha256(cache_with_kernel.read_bytes()).hexdigest() == (
        _record(cache_with_kernel).read_text().strip()
    )
    _check_kernel_works()


def test_a_library_is_loaded_only_when_its_bytes_are_the_recorded_ones(
    cache_with_kernel: Path,
) -> None:
    good = cache_with_kernel.read_bytes()
    assert _verified_image(cache_with_kernel) == good
    flipped = bytearray(good)
    flipped[len(flipped) // 2] ^= 0xFF  # same size, one byte changed
    cache_with_kernel.write_bytes(bytes(flipped))
    assert _verified_image(cache_with_kernel) is None  # so it is rebuilt
    cache_with_kernel.write_bytes(good)
    _record(cache_with_kernel).chmod(0o664)  # a record others may write is no record
    assert _verified_image(cache_with_kernel) is None
    _record(cache_with_kernel).unlink()  # nor is a library with none (an older inon's)
    assert _verified_image(cache_with_kernel) is None


def test_a_planted_library_is_never_loaded(
    cache_with_kernel: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # someone who can write the cache puts their own library where inon's lives, with a
    # record of its hash that anyone may write
    marker = tmp_path / "marker"
    monkeypatch.setenv("INON_TEST_MARKER", str(marker))
    source = tmp_path / "evil.c"
    source.write_text(_EVIL_C)
    target = cache_with_kernel
    subprocess.run(["cc", "-shared", "-fPIC", str(source), "-o", str(target)], check=True)
    planted = target.read_bytes()
    _record(target).write_text(hashlib.sha256(planted).hexdigest() + "\n")
    _record(target).chmod(0o666)
    _library()
    assert not marker.exists(), "inon ran code it did not build"
    assert target.read_bytes() != planted  # rebuilt in its place
    _check_kernel_works()
