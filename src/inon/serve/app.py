"""The HTTP service: one loaded `Predictor` behind versioned endpoints, and the page at `/`.

    GET  /v1/health            liveness (no token needed)
    GET  /v1/model             the model card
    GET  /v1/objects           the objects the service can name (for the page's lists)
    POST /v1/predict           multipart: grasped, target, [min_confidence], [images],
                               [target_pixel | target_box | target_point + intrinsics] and
                               pre_color + pre_depth + post_color + post_depth, or a bag
    POST /v1/predict/objects   JSON {grasped, target, [min_confidence]}: object data alone
    GET  /v1/samples           the pairs the page offers as simulated sample trials
    GET  /v1/samples/trial     ?grasped=&target=&trial=: a simulated trial's scan files
    GET  /v1/metrics           Prometheus text format
    GET  /                     the page (drop in two scans or pick a sample, see the verdict)

The answer of /v1/predict is the JSON `inon predict` prints for the same scans
(`Predictor.answer`). Every refusal is `{"error": one line, "status": code}` with a 4xx; an
unexpected failure is a 500 with the same shape, logged, and the service goes on.
"""

from __future__ import annotations

import math
import os
from collections.abc import MutableMapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from fastapi import FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, Field, ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from inon import __version__
from inon.errors import MAX_NAME_CHARS, InonError
from inon.predict import Prediction, Predictor
from inon.serve.batching import DEFAULT_MAX_BATCH, Batcher
from inon.serve.card import model_card
from inon.serve.errors import ServeError
from inon.serve.forms import parse_form
from inon.serve.freshness import RegistryWatch
from inon.serve.images import change_images
from inon.serve.keeper import Keeper
from inon.serve.metrics import CONTENT_TYPE, ServiceMetrics
from inon.serve.reload import ModelReload
from inon.serve.review import add_review_routes
from inon.serve.samples import SampleTrials
from inon.serve.security import ServiceMiddleware
from inon.serve.uploads import BAG_FIELD, scans_from_uploads
from inon.trials.errors import TrialsError
from inon.trials.location import LocationRequest, parse_location

DEFAULT_MAX_UPLOAD_BYTES = 16 * 1024 * 1024  # a two-frame 640x480 bag is ~3 MB
# Bodies up to this size (64x48 scans: ~45 kB) are decoded on the event loop itself; larger
# ones (640x480: ~4 MB) in a worker thread, so a slow decode never stalls the other requests.
INLINE_BODY_BYTES = 256 * 1024
PAGE_FILES = ("index.html", "app.js", "style.css")
_PAGE_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}

MinConfidence = Annotated[float | None, Field(ge=0.5, le=1.0)]


class PredictFields(BaseModel):
    """The text fields of a /v1/predict form (beside the scan files or the bag)."""

    grasped: str = Field(description="Grasped object (O_G), by name.", max_length=MAX_NAME_CHARS)
    target: str = Field(description="Target object (O_T), by name.", max_length=MAX_NAME_CHARS)
    min_confidence: MinConfidence = Field(
        None, description="Decide yes / no / abstain at this confidence."
    )
    images: bool = Field(False, description="Add the change images the page shows.")
    target_pixel: str | None = Field(
        None,
        description="Where the target is: a pixel 'U,V' of the colour image (column, row; "
        "pixel centres at whole numbers).",
        examples=["352,221"],
    )
    target_box: str | None = Field(
        None,
        description="Where the target is: a box 'U0,V0,U1,V1' of the colour image (pixels "
        "U0 <= u < U1, V0 <= v < V1).",
        examples=["280,150,440,310"],
    )
    target_point: str | None = Field(
        None,
        description="Where the target is: a 3D point 'X,Y,Z' in metres in the colour "
        "camera's optical frame (x right, y down, z forward); needs `intrinsics`.",
        examples=["0.021,-0.013,0.55"],
    )
    intrinsics: str | None = Field(
        None,
        description="'FX,FY,CX,CY' of the colour image, to project `target_point`.",
        examples=["615.0,615.5,320.5,240.5"],
    )

    def target_location(self) -> LocationRequest | None:
        """The one target location the form gives (None: none); a ServeError otherwise."""
        try:
            return parse_location(
                pixel=self.target_pixel,
                box=self.target_box,
                point=self.target_point,
                intrinsics=self.intrinsics,
            )
        except TrialsError as error:
            raise ServeError(error.reason) from None


def predict_fields(fields: dict[str, str]) -> PredictFields:
    """The form's fields, validated; one line naming the first bad field otherwise."""
    try:
        return PredictFields.model_validate(fields)
    except ValidationError as error:
        raise ServeError(_problems_message(error.errors())) from None


_FILE_FIELDS = {
    "pre_color": "Pre scan, colour: PNG/JPEG, or an HxWx3 uint8 .npy.",
    "pre_depth": "Pre scan, depth: 16-bit PNG or integer .npy in mm, or a float .npy in m.",
    "post_color": "Post scan, colour.",
    "post_depth": "Post scan, depth.",
    BAG_FIELD: "Instead of the four scans: one bag (first frame pre, last post).",
}
# The form /v1/predict reads (it parses the body itself, so FastAPI cannot infer this).
PREDICT_REQUEST_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["grasped", "target"],
                    "properties": {
                        **PredictFields.model_json_schema()["properties"],
                        **{
                            name: {"type": "string", "format": "binary", "description": text}
                            for name, text in _FILE_FIELDS.items()
                        },
                    },
                }
            }
        },
    }
}


class ObjectsRequest(BaseModel):
    grasped: str = Field(description="Grasped object (O_G), by name.", max_length=MAX_NAME_CHARS)
    target: str = Field(description="Target object (O_T), by name.", max_length=MAX_NAME_CHARS)
    min_confidence: MinConfidence = None


def _checked(prediction: Prediction) -> Prediction:
    """A non-finite probability is never an answer."""
    for relation, p in (("in", prediction.p_in), ("on", prediction.p_on)):
        if p is not None and not math.isfinite(p):
            raise ServeError(
                f"the model gave a non-finite P({relation}) for these inputs ({p}); "
                "check the scans' depth values (metres) and the model folder"
            )
    return prediction


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message, "status": status}, status_code=status)


def _problems_message(problems: Sequence[Any]) -> str:
    """One line for a list of validation errors (pydantic's): the first, naming its field."""
    if not problems:
        return "invalid request"
    first = problems[0]
    where = ".".join(str(part) for part in first.get("loc", ()) if part not in ("body", "query"))
    message = str(first.get("msg", "invalid"))
    if first.get("type") == "missing":
        message = "missing"
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    return f"{where or 'request'}: {message}{more}"


def create_app(
    predictor: Predictor,
    *,
    model_dir: str | Path | None = None,
    token: str | None = None,
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
    samples: SampleTrials | None = None,
    max_batch: int = DEFAULT_MAX_BATCH,
    metrics_dir: Path | None = None,
    keeper: Keeper | None = None,
    reload: ModelReload | None = None,
) -> FastAPI:
    """The service's ASGI application around a loaded predictor.

    token: required on every request but /v1/health when given (`inon serve` insists on one
    when it binds beyond loopback). max_upload_bytes: larger request bodies get a 413.
    samples: simulated sample trials for the page (None: the page offers none).
    max_batch: most scan predictions of concurrent requests answered in one model call
    (`inon.serve.batching`; 1: each alone). metrics_dir: count in prometheus_client's
    multiprocess mode into this folder (one service of several worker processes).
    keeper: keep every scan answer (`inon.serve.keeper`) and offer the review page at /review
    (None: nothing kept, no review page). reload: follow the model folder, answering with
    the new model once it was replaced (`inon.serve.reload`).
    """
    if max_upload_bytes <= 0:
        raise ServeError("the upload limit must be positive", status=500)
    metrics = ServiceMetrics(multiprocess_dir=metrics_dir)
    metrics.model.labels(
        predictor.folder.training.row or "",
        ",".join(sorted(predictor.saved.models)),
        str(predictor.saved.config.object_data).lower(),
    ).set(1)
    card = model_card(predictor, model_dir)
    app = FastAPI(
        title="inon",
        version=__version__,
        summary="Did the dropped object land IN or ON the target? Answers from RGB-D scans.",
        docs_url="/v1/docs",
        openapi_url="/v1/openapi.json",
        redoc_url=None,
        # The service keeps its own Prometheus metrics; FastAPI's OpenTelemetry hooks stay off
        # (and never export, whatever the environment says).
        telemetry={
            "tracing": False,
            "metrics": False,
            "logs": False,
            "operation_spans": False,
            "auto_configure": False,
        },
    )
    batcher = Batcher(predictor, max_batch=max_batch)
    watch = RegistryWatch(predictor)
    app.state.predictor = predictor
    app.state.metrics = metrics
    app.state.batcher = batcher

    def follow_model() -> None:
        """Answer with the replaced model folder's model from now on, once it is loaded."""
        fresh = None if reload is None else reload.check()
        if fresh is None:
            return
        vars(predictor).update(vars(fresh))  # every part of the service holds `predictor`
        card.clear()
        card.update(model_card(predictor, model_dir))
        if keeper is not None:
            keeper.model = predictor.model_name

    @app.exception_handler(InonError)
    async def inon_error(_: Request, error: InonError) -> JSONResponse:
        return _error(getattr(error, "status", 422), str(error))

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_: Request, error: RequestValidationError) -> JSONResponse:
        return _error(422, _problems_message(error.errors()))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, error: StarletteHTTPException) -> JSONResponse:
        return _error(error.status_code, str(error.detail))

    @app.get("/v1/health")
    def health() -> dict[str, Any]:
        return {
            "status": "ok",
            "version": __version__,
            "relations": sorted(predictor.saved.models),
            "worker": os.getpid(),  # which worker process answered (`inon serve --workers`)
        }

    @app.get("/v1/model")
    def model() -> dict[str, Any]:
        follow_model()
        return card

    @app.get("/v1/objects")
    def objects() -> dict[str, Any]:
        watch.check()
        return {
            "objects": [
                {"name": o.name, "container": o.is_container, "fold": o.fold}
                for o in predictor.objects
            ]
        }

    @app.post("/v1/predict", openapi_extra=PREDICT_REQUEST_BODY)
    async def predict(request: Request) -> Response:
        body = await request.body()  # bounded by the middleware's upload limit
        form = parse_form(body, request.headers.get("content-type", ""))
        fields = predict_fields(form.fields)
        request_location = fields.target_location()
        follow_model()
        watch.check()
        uploads = form.files
        if len(body) <= INLINE_BODY_BYTES and BAG_FIELD not in uploads:
            pre, post, source = scans_from_uploads(uploads)  # ~0.1 ms: not worth a thread
        else:
            pre, post, source = await run_in_threadpool(scans_from_uploads, uploads)
        location = None
        if request_location is not None:
            try:
                location = request_location.located(pre.rgb.shape[1], pre.rgb.shape[0])
            except TrialsError as error:
                raise ServeError(error.reason) from None
        prediction = _checked(
            await batcher.predict(
                pre,
                post,
                grasped=fields.grasped,
                target=fields.target,
                target_location=location,
            )
        )
        metrics.answers.labels(source).inc()
        answer = predictor.answer(prediction, fields.min_confidence)
        if keeper is not None:
            inline = len(body) <= INLINE_BODY_BYTES and BAG_FIELD not in uploads
            answer["kept"] = await keeper.keep_async(
                pre,
                post,
                answer,
                source=source,
                inline=inline,
                target_location=None if location is None else location.to_json(),
            )
        if fields.images:
            answer["images"] = await run_in_threadpool(change_images, pre, post)
        return JSONResponse(answer)

    @app.post("/v1/predict/objects")
    def predict_objects(request: ObjectsRequest) -> dict[str, Any]:
        follow_model()
        watch.check()
        prediction = _checked(
            predictor.predict_prior(grasped=request.grasped, target=request.target)
        )
        metrics.answers.labels("objects").inc()
        return predictor.answer(prediction, request.min_confidence)

    @app.get("/v1/samples")
    def sample_pairs() -> dict[str, Any]:
        if samples is None:
            return {"pairs": []}
        return {"pairs": samples.pairs()}

    @app.get("/v1/samples/trial")
    def sample_trial(
        grasped: Annotated[str, Query(max_length=MAX_NAME_CHARS)],
        target: Annotated[str, Query(max_length=MAX_NAME_CHARS)],
        trial: Annotated[int, Query(ge=0, le=99)] = 0,
    ) -> dict[str, Any]:
        if samples is None:
            raise ServeError("this service offers no sample trials", status=404)
        watch.check()
        g, t = predictor.objects.resolve(grasped), predictor.objects.resolve(target)
        return samples.sample(g.name, t.name, trial)

    @app.get("/v1/metrics")
    def prometheus() -> Response:
        return Response(metrics.text(), media_type=CONTENT_TYPE)

    @app.get("/", response_class=HTMLResponse)
    def page() -> Response:
        return _page_file("index.html")

    @app.get("/page/{name}")
    def page_asset(name: str) -> Response:
        if name not in PAGE_FILES:
            raise ServeError(f"no page file {name!r}", status=404)
        return _page_file(name)

    if keeper is not None:
        add_review_routes(app, keeper.store)

    def route_of(scope: MutableMapping[str, Any]) -> str:
        """The route template a request matched (bounded label values for the metrics): the
        router leaves the route it chose in the scope; a request refused before routing (a
        missing token) is matched here."""
        chosen = scope.get("route")
        if chosen is not None:
            return str(getattr(chosen, "path", "other"))
        for route in app.router.routes:
            match, _ = route.matches(scope)
            if match == Match.FULL:
                return getattr(route, "path", "other")
        return "other"

    app.add_middleware(
        ServiceMiddleware,
        metrics=metrics,
        token=token,
        max_body_bytes=max_upload_bytes,
        route_of=route_of,
    )
    return app


def _page_file(name: str) -> Response:
    data = resources.files("inon.serve").joinpath("page", name).read_bytes()
    media = _PAGE_TYPES[Path(name).suffix]
    return Response(data, media_type=media, headers={"cache-control": "no-cache"})
