"""A Python client of `inon serve`: the answers of `inon predict` over HTTP, in milliseconds.

    from inon.client import InonClient
    from inon.ingest.scans import read_scan

    with InonClient("http://127.0.0.1:8000") as client:
        pre = read_scan(["pre.png", "pre_depth.png"], which="pre")
        post = read_scan(["post.png", "post_depth.png"], which="post")
        print(client.predict(pre, post, grasped="063-f_marbles", target="065-a_cups"))

One client keeps one HTTP/1.1 connection open (reconnecting when the server closed it); use
one client per thread. Standard library only (`http.client`), so the client costs little
time of its own. A refusal by the service raises `ServiceError` with its status and message.
"""

from __future__ import annotations

import base64
import http.client
import io
import json
import secrets
import urllib.parse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from inon.errors import InonError
from inon.ingest.scans import Scan
from inon.trials.location import TargetLocation, location_fields

ScanInput = Scan | Sequence[str | Path]  # a Scan, or (colour file, depth file)
Encoding = Literal["npy", "png"]


class ServiceError(InonError):
    """The service refused a request (status 4xx) or failed (5xx): its one-line message."""

    def __init__(self, status: int, message: str, url: str = "") -> None:
        self.status = status
        self.message = message
        self.url = url
        super().__init__(f"{url}: HTTP {status}: {message}" if url else f"HTTP {status}: {message}")


def encode_scan(scan: Scan, encoding: Encoding = "npy") -> tuple[bytes, bytes, str, str]:
    """(colour bytes, depth bytes, colour file name, depth file name) of a scan.

    npy: the arrays as they are (uint8 HxWx3 colour, float32 metres depth; cheapest to make
    and to read). png: an 8-bit colour PNG and a 16-bit depth PNG in millimetres, as a camera
    driver's files would be (depth rounded to the millimetre).
    """
    if encoding == "npy":
        return (
            _npy(np.ascontiguousarray(scan.rgb, np.uint8)),
            _npy(np.ascontiguousarray(scan.depth, np.float32)),
            "color.npy",
            "depth.npy",
        )
    from PIL import Image

    millimetres = np.nan_to_num(np.asarray(scan.depth, np.float64) * 1000.0, nan=0.0)
    depth = np.clip(np.rint(millimetres), 0, 65535).astype(np.uint16)
    color_png, depth_png = io.BytesIO(), io.BytesIO()
    Image.fromarray(np.ascontiguousarray(scan.rgb, np.uint8)).save(color_png, format="PNG")
    Image.fromarray(depth).save(depth_png, format="PNG")
    return color_png.getvalue(), depth_png.getvalue(), "color.png", "depth.png"


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _scan_files(which: str, scan: ScanInput, encoding: Encoding) -> list[tuple[str, str, bytes]]:
    if isinstance(scan, Scan):
        color, depth, color_name, depth_name = encode_scan(scan, encoding)
        return [
            (f"{which}_color", color_name, color),
            (f"{which}_depth", depth_name, depth),
        ]
    paths = [Path(p) for p in scan]
    if len(paths) != 2:
        raise InonError(f"{which} scan: give a Scan or (colour file, depth file), got {scan!r}")
    return [
        (f"{which}_color", paths[0].name, paths[0].read_bytes()),
        (f"{which}_depth", paths[1].name, paths[1].read_bytes()),
    ]


def multipart_body(
    fields: Mapping[str, str], files: Sequence[tuple[str, str, bytes]]
) -> tuple[bytes, str]:
    """(body, content type) of a multipart/form-data request."""
    boundary = f"inon-{secrets.token_hex(12)}"
    parts: list[bytes] = []
    for name, value in fields.items():
        parts.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"\r\n\r\n'
            f"{value}\r\n".encode()
        )
    for name, filename, data in files:
        parts.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; '
            f'filename="{filename}"\r\nContent-Type: application/octet-stream\r\n\r\n'.encode()
        )
        parts.append(data)
        parts.append(b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


class InonClient:
    """A connection to one `inon serve`."""

    def __init__(
        self, url: str = "http://127.0.0.1:8000", *, token: str | None = None, timeout: float = 30
    ) -> None:
        parsed = urllib.parse.urlsplit(url)
        if parsed.scheme not in ("http", "https") or not parsed.hostname:
            raise InonError(f"not an http(s) URL of an inon service: {url!r}")
        self.url = url.rstrip("/")
        self._https = parsed.scheme == "https"
        self._host = parsed.hostname
        self._port = parsed.port
        self._prefix = parsed.path.rstrip("/")
        self._timeout = timeout
        self._headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._connection: http.client.HTTPConnection | None = None

    # --- the endpoints

    def health(self) -> dict[str, Any]:
        return self._get("/v1/health")

    def model_card(self) -> dict[str, Any]:
        return self._get("/v1/model")

    def objects(self) -> list[dict[str, Any]]:
        return list(self._get("/v1/objects")["objects"])

    def metrics(self) -> str:
        return self._checked("/v1/metrics", *self.request("GET", "/v1/metrics")).decode("utf-8")

    def predict(
        self,
        pre: ScanInput,
        post: ScanInput,
        *,
        grasped: str,
        target: str,
        min_confidence: float | None = None,
        images: bool = False,
        encoding: Encoding = "npy",
        target_location: TargetLocation | None = None,
    ) -> dict[str, Any]:
        """The answer of `inon predict` for a pre and a post scan (Scans, or each a pair of
        files: colour PNG/JPEG and depth 16-bit PNG / .npy). target_location: where the
        target is in the scans (`inon.trials.TargetLocation`, in the pixels of the scans
        sent)."""
        files = _scan_files("pre", pre, encoding) + _scan_files("post", post, encoding)
        return self._predict(files, grasped, target, min_confidence, images, target_location)

    def predict_bag(
        self,
        bag: str | Path,
        *,
        grasped: str,
        target: str,
        min_confidence: float | None = None,
        target_location: TargetLocation | None = None,
    ) -> dict[str, Any]:
        """The answer for one bag file (first frame pre, last post)."""
        path = Path(bag)
        files = [("bag", path.name, path.read_bytes())]
        return self._predict(files, grasped, target, min_confidence, False, target_location)

    def predict_objects(
        self, *, grasped: str, target: str, min_confidence: float | None = None
    ) -> dict[str, Any]:
        """P(in), P(on) from object data alone (no scans)."""
        payload: dict[str, str | float] = {"grasped": grasped, "target": target}
        if min_confidence is not None:
            payload["min_confidence"] = min_confidence
        body = json.dumps(payload).encode("utf-8")
        return self._post("/v1/predict/objects", body, "application/json")

    def predict_multipart(self, body: bytes, content_type: str) -> tuple[int, bytes]:
        """POST a ready-made multipart body to /v1/predict: (status, body), nothing raised
        (for benchmarks and tests that send bad uploads on purpose)."""
        return self.request("POST", "/v1/predict", body, {"Content-Type": content_type})

    # --- plumbing

    def _predict(
        self,
        files: list[tuple[str, str, bytes]],
        grasped: str,
        target: str,
        min_confidence: float | None,
        images: bool,
        target_location: TargetLocation | None = None,
    ) -> dict[str, Any]:
        fields = {"grasped": grasped, "target": target}
        if target_location is not None:
            fields.update(location_fields(target_location))
        if min_confidence is not None:
            fields["min_confidence"] = repr(float(min_confidence))
        if images:
            fields["images"] = "true"
        body, content_type = multipart_body(fields, files)
        return self._post("/v1/predict", body, content_type)

    def _get(self, path: str) -> dict[str, Any]:
        return json.loads(self._checked(path, *self.request("GET", path)))

    def _post(self, path: str, body: bytes, content_type: str) -> dict[str, Any]:
        answer = self.request("POST", path, body, {"Content-Type": content_type})
        return json.loads(self._checked(path, *answer))

    def _checked(self, path: str, status: int, data: bytes) -> bytes:
        """The body of a successful answer; a ServiceError with the service's message."""
        if status < 400:
            return data
        try:
            message = str(json.loads(data)["error"])
        except (ValueError, KeyError, TypeError):
            message = data[:200].decode("utf-8", "replace") or http.client.responses[status]
        raise ServiceError(status, message, self.url + path)

    def request(
        self,
        method: str,
        path: str,
        body: bytes | None = None,
        headers: Mapping[str, str] | None = None,
    ) -> tuple[int, bytes]:
        """One request on the kept connection: (status, body). Retried once on a fresh
        connection when the kept one turns out closed by the server."""
        all_headers = {**self._headers, **(headers or {})}
        for attempt in (0, 1):
            connection = self._connect()
            try:
                connection.request(method, self._prefix + path, body=body, headers=all_headers)
                response = connection.getresponse()
                data = response.read()
            except (ConnectionError, http.client.BadStatusLine, http.client.CannotSendRequest):
                self.close()
                if attempt:
                    raise
                continue
            if response.will_close:
                self.close()
            return response.status, data
        raise AssertionError("unreachable")

    def _connect(self) -> http.client.HTTPConnection:
        if self._connection is None:
            cls = http.client.HTTPSConnection if self._https else http.client.HTTPConnection
            self._connection = cls(self._host, self._port, timeout=self._timeout)
        return self._connection

    def close(self) -> None:
        if self._connection is not None:
            self._connection.close()
            self._connection = None

    def __enter__(self) -> InonClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def basic_auth_header(token: str) -> str:
    """The `Authorization` value a browser sends for the token given as a Basic password."""
    return "Basic " + base64.b64encode(f"inon:{token}".encode()).decode("ascii")
