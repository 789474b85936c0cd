"""Predictions of concurrent requests run together: one model call per batch, on one thread.

A 64x48 prediction is two small networks whose cost is mostly per call (Python, torch
dispatch), not per trial: a batch of 8 costs ~3x one trial, not 8x. The `Batcher` queues
the requests that arrive while the model is busy and answers them in the next call, so an idle
service still answers a lone request at once (a batch of one: no added wait), and a busy one
spends far less CPU per answer.

Batched answers are the very answers of one-at-a-time prediction, bit for bit: the
convolutions (`inon.models.convpool.conv_pool`) work sample by sample already, and inside a
batch every linear layer multiplies each row on its own (`RowwiseLinear`), since a BLAS matrix
product of M rows rounds differently from M products of one row (by ~1e-8 in a probability,
which would break "the service answers what `inon predict` answers").
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import torch
from torch.overrides import TorchFunctionMode

from inon.errors import InonError
from inon.predict import Prediction, Predictor, Scan

DEFAULT_MAX_BATCH = 16


class RowwiseLinear(TorchFunctionMode):
    """Inside this mode `torch.nn.functional.linear` of an (M, K) input computes each of the M
    rows as its own one-row product: what predicting that row alone computes."""

    def __torch_function__(
        self,
        func: Callable[..., Any],
        types: Sequence[type],
        args: Sequence[Any] = (),
        kwargs: Mapping[str, Any] | None = None,
    ) -> Any:
        kwargs = kwargs or {}
        if func is torch.nn.functional.linear and args and args[0].dim() == 2:
            rows = args[0]
            if rows.shape[0] > 1:
                rest = args[1:]
                return torch.cat([func(rows[i : i + 1], *rest, **kwargs) for i in range(len(rows))])
        return func(*args, **kwargs)


@dataclass
class _Job:
    pre: Scan
    post: Scan
    grasped: str
    target: str
    future: asyncio.Future[Prediction] = field(repr=False)


class Batcher:
    """Answers `predict` calls of one event loop's requests in batches of up to `max_batch`,
    on one thread of its own (the event loop stays free to read the next requests)."""

    def __init__(self, predictor: Predictor, *, max_batch: int = DEFAULT_MAX_BATCH) -> None:
        if max_batch < 1:
            raise ValueError("max_batch must be at least 1")
        self.predictor = predictor
        self.max_batch = max_batch
        self._pending: list[_Job] = []
        self._draining: asyncio.Task[None] | None = None
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="inon-model")
        self.batches = 0  # how many model calls were made, and for how many trials
        self.trials = 0

    async def predict(self, pre: Scan, post: Scan, *, grasped: str, target: str) -> Prediction:
        """P(in), P(on) for one trial, as `Predictor.predict` gives it."""
        # Unknown names fail this request alone, before it joins a batch.
        grasped = self.predictor.objects.resolve(grasped).name
        target = self.predictor.objects.resolve(target).name
        loop = asyncio.get_running_loop()
        job = _Job(pre, post, grasped, target, loop.create_future())
        self._pending.append(job)
        if self._draining is None:
            self._draining = loop.create_task(self._drain())
        return await job.future

    async def _drain(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            while self._pending:
                batch = self._pending[: self.max_batch]
                del self._pending[: self.max_batch]
                try:
                    results = await loop.run_in_executor(self._executor, self._run, batch)
                except BaseException as error:  # noqa: BLE001 - each request gets the failure
                    results = [error] * len(batch)
                for job, result in zip(batch, results, strict=True):
                    if job.future.done():  # the request was cancelled (its client left)
                        continue
                    if isinstance(result, BaseException):
                        job.future.set_exception(result)
                    else:
                        job.future.set_result(result)
        finally:
            self._draining = None

    def _run(self, batch: list[_Job]) -> list[Prediction | BaseException]:
        self.batches += 1
        self.trials += len(batch)
        try:
            # A batch of one is a plain prediction already (and the mode costs ~1 ms).
            with RowwiseLinear() if len(batch) > 1 else contextlib.nullcontext():
                return list(
                    self.predictor.predict_many(
                        [job.pre for job in batch],
                        [job.post for job in batch],
                        [job.grasped for job in batch],
                        [job.target for job in batch],
                    )
                )
        except InonError:
            if len(batch) == 1:
                raise
        # One trial spoils the batch (a non-finite answer, say): each alone, so only it fails.
        out: list[Prediction | BaseException] = []
        for job in batch:
            try:
                alone = self.predictor.predict
                out.append(alone(job.pre, job.post, grasped=job.grasped, target=job.target))
            except InonError as error:
                out.append(error)
        return out

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
