"""Predictions of concurrent requests run together: one model call per batch.

A 64x48 prediction is two small networks whose cost is mostly per call (Python, torch
dispatch), not per trial, so answering the requests that arrived together in one call spends
less CPU per answer. The `Batcher` queues the requests of one turn of the event loop and
answers them in the next: an idle service answers a lone request at once (a batch of one, no
added wait), and a busy one batches whatever arrived while the model ran.

The model runs on the event loop's own thread. A service process is one core's worth of
Python (`inon serve --workers N` for more), and a model thread beside the loop only made the
two trade Python's global lock: every hand-over waited up to the interpreter's switch
interval (5 ms), which was most of a 64x48 answer's latency under load. While the model runs,
arriving requests wait in the socket's buffers and join the next batch.

Batched answers are the very answers of one-at-a-time prediction, bit for bit, on any CPU:
`Predictor.predict_many` runs a batch through the models' row-wise twins
(`inon.models.rowwise`), so "the service answers what `inon predict` answers" holds.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field

from inon.errors import InonError
from inon.predict import Prediction, Predictor, Scan
from inon.trials.location import TargetLocation

DEFAULT_MAX_BATCH = 16


@dataclass
class _Job:
    pre: Scan
    post: Scan
    grasped: str
    target: str
    target_location: TargetLocation | None
    future: asyncio.Future[Prediction] = field(repr=False)


class Batcher:
    """Answers the `predict` calls of one event loop's requests in batches of up to
    `max_batch`, one model call per batch, on the loop's thread."""

    def __init__(self, predictor: Predictor, *, max_batch: int = DEFAULT_MAX_BATCH) -> None:
        if max_batch < 1:
            raise ValueError("max_batch must be at least 1")
        self.predictor = predictor
        self.max_batch = max_batch
        self._pending: list[_Job] = []
        self._draining: asyncio.Task[None] | None = None
        self.batches = 0  # how many model calls were made, and for how many trials
        self.trials = 0

    async def predict(
        self,
        pre: Scan,
        post: Scan,
        *,
        grasped: str,
        target: str,
        target_location: TargetLocation | None = None,
    ) -> Prediction:
        """P(in), P(on) for one trial, as `Predictor.predict` gives it."""
        # Unknown names fail this request alone, before it joins a batch.
        grasped = self.predictor.objects.resolve(grasped).name
        target = self.predictor.objects.resolve(target).name
        loop = asyncio.get_running_loop()
        job = _Job(pre, post, grasped, target, target_location, loop.create_future())
        self._pending.append(job)
        if self._draining is None:
            # Runs in the loop's next turn: the requests read in this one join the batch.
            self._draining = loop.create_task(self._drain())
        return await job.future

    async def _drain(self) -> None:
        try:
            while self._pending:
                batch = self._pending[: self.max_batch]
                del self._pending[: self.max_batch]
                try:
                    results = self._run(batch)
                except Exception as error:  # noqa: BLE001 - each request gets the failure
                    results = [error] * len(batch)
                for job, result in zip(batch, results, strict=True):
                    if job.future.done():  # the request was cancelled (its client left)
                        continue
                    if isinstance(result, BaseException):
                        job.future.set_exception(result)
                    else:
                        job.future.set_result(result)
                if self._pending:
                    await asyncio.sleep(0)  # answer this batch before the next one
        finally:
            self._draining = None

    def _run(self, batch: list[_Job]) -> list[Prediction | BaseException]:
        self.batches += 1
        self.trials += len(batch)
        try:
            return list(
                self.predictor.predict_many(
                    [job.pre for job in batch],
                    [job.post for job in batch],
                    [job.grasped for job in batch],
                    [job.target for job in batch],
                    target_locations=[job.target_location for job in batch],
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
                out.append(
                    alone(
                        job.pre,
                        job.post,
                        grasped=job.grasped,
                        target=job.target,
                        target_location=job.target_location,
                    )
                )
            except InonError as error:
                out.append(error)
        return out
