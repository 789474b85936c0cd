"""The HTTP service: one loaded `Predictor` behind versioned endpoints, and the page at `/`.

    GET  /v1/health            liveness (no token needed)
    GET  /v1/model             the model card
    GET  /v1/objects           the objects the service can name (for the page's lists)
    POST /v1/predict           multipart: grasped, target, [min_confidence], [images] and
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
from collections.abc import MutableMapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from fastapi import FastAPI, File, Form, Query, Request, UploadFile
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from inon import __version__
from inon.errors import InonError
from inon.predict import Prediction, Predictor
from inon.serve.card import model_card
from inon.serve.errors import ServeError
from inon.serve.metrics import CONTENT_TYPE, ServiceMetrics
from inon.serve.samples import SampleTrials
from inon.serve.security import ServiceMiddleware
from inon.serve.uploads import BAG_FIELD, SCAN_FIELDS, Upload, scans_from_uploads

DEFAULT_MAX_UPLOAD_BYTES = 16 * 1024 * 1024  # a two-frame 640x480 bag is ~3 MB
PAGE_FILES = ("index.html", "app.js", "style.css")
_PAGE_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}

MinConfidence = Annotated[float | None, Field(ge=0.5, le=1.0)]


class ObjectsRequest(BaseModel):
    grasped: str = Field(description="Grasped object (O_G), by name.")
    target: str = Field(description="Target object (O_T), by name.")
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


def _validation_message(error: RequestValidationError) -> str:
    """One line for FastAPI's list of validation errors: the first, naming its field."""
    problems = error.errors()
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
) -> FastAPI:
    """The service's ASGI application around a loaded predictor.

    token: required on every request but /v1/health when given (`inon serve` insists on one
    when it binds beyond loopback). max_upload_bytes: larger request bodies get a 413.
    samples: simulated sample trials for the page (None: the page offers none).
    """
    if max_upload_bytes <= 0:
        raise ServeError("the upload limit must be positive", status=500)
    metrics = ServiceMetrics()
    metrics.model.labels(
        str(predictor.saved.metadata.get("row", "")),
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
    app.state.predictor = predictor
    app.state.metrics = metrics

    @app.exception_handler(InonError)
    async def inon_error(_: Request, error: InonError) -> JSONResponse:
        return _error(getattr(error, "status", 422), str(error))

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_: Request, error: RequestValidationError) -> JSONResponse:
        return _error(422, _validation_message(error))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, error: StarletteHTTPException) -> JSONResponse:
        return _error(error.status_code, str(error.detail))

    @app.get("/v1/health")
    def health() -> dict[str, Any]:
        return {"status": "ok", "version": __version__, "relations": sorted(predictor.saved.models)}

    @app.get("/v1/model")
    def model() -> dict[str, Any]:
        return card

    @app.get("/v1/objects")
    def objects() -> dict[str, Any]:
        return {
            "objects": [
                {"name": o.name, "container": o.is_container, "fold": o.fold}
                for o in predictor.objects
            ]
        }

    @app.post("/v1/predict")
    def predict(
        grasped: Annotated[str, Form(description="Grasped object (O_G), by name.")],
        target: Annotated[str, Form(description="Target object (O_T), by name.")],
        min_confidence: Annotated[float | None, Form(ge=0.5, le=1.0)] = None,
        images: Annotated[bool, Form(description="Add the change images the page shows.")] = False,
        pre_color: Annotated[
            UploadFile | None, File(description="Pre scan, colour PNG/JPEG")
        ] = None,
        pre_depth: Annotated[
            UploadFile | None, File(description="Pre scan depth: 16-bit PNG / .npy mm, .npy m")
        ] = None,
        post_color: Annotated[UploadFile | None, File()] = None,
        post_depth: Annotated[UploadFile | None, File()] = None,
        bag: Annotated[
            UploadFile | None, File(description="One bag: first frame pre, last post")
        ] = None,
    ) -> dict[str, Any]:
        given = (pre_color, pre_depth, post_color, post_depth, bag)
        files = dict(zip((*SCAN_FIELDS, BAG_FIELD), given, strict=True))
        uploads = {
            name: Upload(name, upload.filename or "", upload.file)
            for name, upload in files.items()
            if upload is not None
        }
        pre, post, source = scans_from_uploads(uploads)
        prediction = _checked(predictor.predict(pre, post, grasped=grasped, target=target))
        metrics.answers.labels(source).inc()
        answer = predictor.answer(prediction, min_confidence)
        if images:
            from inon.serve.images import change_images

            answer["images"] = change_images(pre, post)
        return answer

    @app.post("/v1/predict/objects")
    def predict_objects(request: ObjectsRequest) -> dict[str, Any]:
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
        grasped: Annotated[str, Query()],
        target: Annotated[str, Query()],
        trial: Annotated[int, Query(ge=0, le=99)] = 0,
    ) -> dict[str, Any]:
        if samples is None:
            raise ServeError("this service offers no sample trials", status=404)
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

    def route_of(scope: MutableMapping[str, Any]) -> str:
        """The route template a request matched (bounded label values for the metrics)."""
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
