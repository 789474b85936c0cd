"""The review page: an operator marks the truth of kept answers, one key or one click each.

    GET  /review                      the page (static: it holds no data; no token needed)
    GET  /review/review.js, .css      its script and style
    GET  /v1/kept                     ?limit=&before=: kept answers, newest first, each with
                                      its pre and post thumbnails (PNG data URIs), what the
                                      detector looked at and its verdict; and the store's counts
    POST /v1/kept/{id}/label          JSON {"in": true|false|null, "on": ..., "skip": bool}:
                                      the truth, written at once; answers the record

The data endpoints sit under /v1 behind the service's token like every other. The page asks
for the token once and keeps it in the tab's sessionStorage (gone when the tab closes, never in
a URL, where logs, history and Referer headers would keep it) and sends it as
`Authorization: Bearer TOKEN`.
"""

from __future__ import annotations

import base64
import io
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, TypedDict

import numpy as np
from fastapi import FastAPI, Query
from fastapi.responses import Response
from PIL import Image
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from inon.serve.errors import KeptError
from inon.serve.kept import KeptAnswer, KeptStore
from inon.trials import POOLED_HEIGHT, POOLED_WIDTH

REVIEW_PATH = "/review"
REVIEW_FILES = ("review.html", "review.js", "review.css")
THUMB_SCALE = 2  # 64x48 cells drawn 2x2 pixels: 128x96
MAX_LIMIT = 200
_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}


class LabelRequest(BaseModel):
    """The truth of one kept answer; a field left out is left as it is."""

    model_config = {"populate_by_name": True, "extra": "forbid"}

    label_in: bool | None = Field(None, alias="in", description="Did it land IN (null: clear).")
    label_on: bool | None = Field(None, alias="on", description="Did it land ON (null: clear).")
    skip: bool | None = Field(None, description="Seen, and left without a truth.")


def _thumbnail(rgb: np.ndarray) -> str:
    """A PNG data URI of a colour scan on the model's 64x48 grid (drawn 2x)."""
    if rgb.shape[:2] != (POOLED_HEIGHT, POOLED_WIDTH):
        factor_y, factor_x = rgb.shape[0] // POOLED_HEIGHT, rgb.shape[1] // POOLED_WIDTH
        if factor_y >= 1 and factor_x >= 1:
            cut = rgb[: POOLED_HEIGHT * factor_y, : POOLED_WIDTH * factor_x].astype(np.float32)
            rgb = cut.reshape(POOLED_HEIGHT, factor_y, POOLED_WIDTH, factor_x, 3).mean((1, 3))
    image = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), mode="RGB")
    image = image.resize(
        (image.width * THUMB_SCALE, image.height * THUMB_SCALE), Image.Resampling.NEAREST
    )
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", compress_level=1)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def review_item(store: KeptStore, answer: KeptAnswer) -> dict[str, object]:
    """One kept answer as the page shows it."""
    item = answer.to_json()
    try:
        scans = store.scans(answer)
        item["thumbnails"] = {"pre": _thumbnail(scans.pre_rgb), "post": _thumbnail(scans.post_rgb)}
    except KeptError as error:
        item["thumbnails"] = None
        item["thumbnail_error"] = error.reason
    # What the detector looked at: the target's location in the scans, as the request gave it
    # (None: the whole scan), in the scans' pixels; the page draws it over the thumbnails.
    item["looked_at"] = {
        "target_location": answer.target_location,
        "scan_width": answer.width,
        "scan_height": answer.height,
    }
    return item


def _page_file(name: str) -> Response:
    data = resources.files("inon.serve").joinpath("page", name).read_bytes()
    return Response(
        data, media_type=_TYPES[Path(name).suffix], headers={"cache-control": "no-cache"}
    )


class LabelChanges(TypedDict, total=False):
    """What a label request changes (keywords of `KeptStore.label`)."""

    label_in: bool | None
    label_on: bool | None
    skipped: bool


def add_review_routes(app: FastAPI, store: KeptStore) -> None:
    """The review page and its endpoints, on `app`, over `store`."""

    @app.get(REVIEW_PATH)
    def review_page() -> Response:
        return _page_file("review.html")

    @app.get(f"{REVIEW_PATH}/{{name}}")
    def review_asset(name: str) -> Response:
        if name not in REVIEW_FILES[1:]:
            raise KeptError(f"no review file {name!r}", status=404)
        return _page_file(name)

    @app.get("/v1/kept")
    async def kept_answers(
        limit: Annotated[int, Query(ge=1, le=MAX_LIMIT)] = 50,
        before: Annotated[int | None, Query(ge=1)] = None,
    ) -> dict[str, Any]:
        def listing() -> dict[str, object]:
            answers = store.newest(limit, before)
            return {
                "answers": [review_item(store, a) for a in answers],
                "counts": store.counts(),
                "more": len(answers) == limit,
            }

        return await run_in_threadpool(listing)

    # On the event loop itself: an UPDATE of one row is ~0.1 ms, less than a thread hand-over.
    @app.post("/v1/kept/{answer_id}/label")
    async def label(answer_id: str, request: LabelRequest) -> dict[str, Any]:
        given = request.model_fields_set
        changes: LabelChanges = {}
        if "label_in" in given:
            changes["label_in"] = request.label_in
        if "label_on" in given:
            changes["label_on"] = request.label_on
        if "skip" in given and request.skip is not None:
            changes["skipped"] = request.skip
        answer = store.label(answer_id, **changes)
        return answer.to_json()
