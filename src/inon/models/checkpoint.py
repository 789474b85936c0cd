"""Checkpoints: safetensors weights plus JSON metadata (encoders, data manifest, versions).

safetensors holds only tensors, so loading a checkpoint never runs code. Loading one made
with other object encoders than the caller's is a clear error: its layers expect other inputs,
and so is one whose weights hold NaN or infinity, or whose bytes no longer hash to the sha256
recorded in it when it was saved (damaged bytes that still read as numbers): never an answer
from it. (Checkpoints saved before the hash was recorded are read without that check.)
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load, save

from inon import __version__
from inon._io import read_bytes, write_bytes
from inon.errors import InonError, short_reason

FORMAT = "inon-checkpoint"
FORMAT_VERSION = 1
DIGEST_KEY = "sha256"  # of the tensor bytes and the rest of the metadata (`_digest`)


class CheckpointError(InonError):
    """A checkpoint that cannot be read, or does not fit what it is loaded for."""


def save_checkpoint(
    path: str | Path, state: dict[str, torch.Tensor], metadata: Mapping[str, object]
) -> None:
    """Write weights and metadata atomically (metadata must be JSON-able)."""
    meta: dict[str, object] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "inon_version": __version__,
    }
    meta |= metadata
    meta.pop(DIGEST_KEY, None)
    tensors = {k: v.detach().contiguous().cpu() for k, v in state.items()}
    blob = save(tensors, metadata={"inon": json.dumps(meta)})
    # The tensors' bytes do not depend on the header (their offsets count from its end), so
    # the digest of this file's data holds for the file that records it.
    meta[DIGEST_KEY] = _digest(_data_section(blob), meta)
    write_bytes(path, save(tensors, metadata={"inon": json.dumps(meta)}))


def _data_section(raw: bytes) -> bytes:
    """A safetensors file's tensor bytes: everything after its 8-byte length and JSON header."""
    return raw[8 + int.from_bytes(raw[:8], "little") :]


def _digest(data: bytes, meta: Mapping[str, object]) -> str:
    """sha256 of the tensor bytes and of the metadata without its own digest."""
    rest = {k: v for k, v in meta.items() if k != DIGEST_KEY}
    digest = hashlib.sha256(data)
    digest.update(json.dumps(rest, sort_keys=True).encode("utf-8"))
    return digest.hexdigest()


def load_checkpoint(
    path: str | Path, *, expect: Mapping[str, object] | None = None
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Weights and metadata; `expect` lists metadata keys that must match (e.g. encoders)."""
    path = Path(path)
    raw = read_bytes(path, CheckpointError, "checkpoint")
    try:
        tensors = load(raw)
        # safetensors keeps string metadata in its JSON header, after an 8-byte length.
        header_len = int.from_bytes(raw[:8], "little")
        header = json.loads(raw[8 : 8 + header_len])
        meta = json.loads(header.get("__metadata__", {}).get("inon", "{}"))
    except (SafetensorError, ValueError, KeyError) as exc:
        raise CheckpointError(
            f"not an inon checkpoint (bad safetensors file): {short_reason(exc)}", path
        ) from exc
    damaged = [
        name
        for name, tensor in tensors.items()
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())
    ]
    if damaged:
        raise CheckpointError(
            f"{len(damaged)} tensor(s) hold NaN or infinite values (e.g. {damaged[0]!r}): "
            "the file is damaged; save or train the model again",
            path,
        )
    if meta.get("format") != FORMAT:
        raise CheckpointError("not an inon checkpoint (no inon metadata)", path)
    recorded = meta.get(DIGEST_KEY)
    if recorded is not None and recorded != _digest(_data_section(raw), meta):
        raise CheckpointError(
            "the file's bytes do not match the sha256 recorded when it was saved: the file is "
            "damaged; save or train the model again",
            path,
        )
    if int(meta.get("format_version", 0)) > FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint format version {meta['format_version']} is newer than this inon "
            f"({FORMAT_VERSION}); upgrade inon",
            path,
        )
    for key, wanted in (expect or {}).items():
        if meta.get(key) != wanted:
            raise CheckpointError(
                f"checkpoint was made with {key}={meta.get(key)!r}, but this run uses {wanted!r}",
                path,
            )
    return tensors, meta
