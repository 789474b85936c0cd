"""The service's side of kept answers: each answered scan request goes into the store
(`inon.serve.kept`) before its answer is sent, and the answer says so ("kept": its id).

Small scans (a 64x48 answer's file: ~40 kB, a fraction of a millisecond) are kept on the event
loop itself, larger ones in a worker thread, as their decoding is. A store that cannot be
written (a full disk) costs the answer nothing but its "kept" field, which is then null; the
failure is logged (and counted in `Keeper.failures`).
"""

from __future__ import annotations

import logging
from typing import Any

from starlette.concurrency import run_in_threadpool

from inon.predict import Scan
from inon.serve.errors import KeptError
from inon.serve.kept import KeptStore
from inon.serve.kept_scans import KeptScans

LOG = logging.getLogger("inon.serve")


class Keeper:
    """Keeps the answers of one served model (`model`: its identity) in `store`."""

    def __init__(self, store: KeptStore, model: str) -> None:
        self.store = store
        self.model = model
        self.failures = 0

    def keep(
        self,
        pre: Scan,
        post: Scan,
        answer: dict[str, object],
        *,
        source: str,
        target_location: Any = None,
    ) -> str | None:
        """The id the answer was kept under (None: it could not be, and the log says why)."""
        try:
            return self.store.keep(
                KeptScans.of_scans(pre, post),
                grasped=str(answer.get("grasped")),
                target=str(answer.get("target")),
                answer=answer,
                model=str(answer.get("model") or self.model),
                source=source,
                target_location=target_location,
            )
        except KeptError as error:
            self.failures += 1
            LOG.error("inon serve: an answer was not kept: %s", error)
            return None

    async def keep_async(
        self,
        pre: Scan,
        post: Scan,
        answer: dict[str, object],
        *,
        source: str,
        inline: bool,
        target_location: Any = None,
    ) -> str | None:
        if inline:
            return self.keep(pre, post, answer, source=source, target_location=target_location)
        return await run_in_threadpool(
            self.keep, pre, post, answer, source=source, target_location=target_location
        )
