"""`inon serve` over real HTTP on 127.0.0.1: the same answers as `inon predict`, one clear 4xx
for every bad upload (and the service goes on), the token, the model card and the metrics."""

from __future__ import annotations

import io
import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from PIL import Image
from prometheus_client.parser import text_string_to_metric_families

from inon.client import InonClient, ServiceError, basic_auth_header, encode_scan, multipart_body
from inon.ingest.bagwriter import BagFrame, write_bag
from inon.predict import Predictor, Scan
from inon.serve.app import create_app
from inon.serve.samples import depth_millimetres
from inon.trials import Trial
from scancases import npy_header, png_header
from servecases import (
    GRASPED,
    TARGET,
    TOKEN,
    cli_predict,
    cli_predict_files,
    random_scans,
    running,
    scans_of,
    simulated,
    write_scan_files,
)


@pytest.fixture(scope="module")
def full_trial() -> Trial:
    """A 640x480 trial of the real simulator (the D415's stream)."""
    return simulated(GRASPED, TARGET, full_res=True)


@pytest.fixture(scope="module")
def pooled_trial() -> Trial:
    return simulated(GRASPED, TARGET, full_res=False, trial=1)


@pytest.mark.parametrize("size", ["640x480", "64x48"])
def test_answers_equal_inon_predict_on_the_same_files(
    size: str,
    full_trial: Trial,
    pooled_trial: Trial,
    client: InonClient,
    served_model: Path,
    ycb_root: Path,
    tmp_path: Path,
) -> None:
    trial = full_trial if size == "640x480" else pooled_trial
    paths = write_scan_files(trial, tmp_path)
    for min_confidence in (None, 0.8):
        expected = cli_predict_files(served_model, ycb_root, paths, min_confidence=min_confidence)
        answer = client.predict(
            (paths["pre_color"], paths["pre_depth"]),
            (paths["post_color"], paths["post_depth"]),
            grasped=GRASPED,
            target=TARGET,
            min_confidence=min_confidence,
        )
        assert answer == expected
    assert set(answer["decision"]) == {"in", "on"}
    assert answer["calibrated"] is saved_calibrated(served_model)
    assert answer["expected_at_this_setting"]["on"]["threshold"] <= 0.8


def test_npy_uploads_and_bags_answer_as_predictor_does(
    full_trial: Trial,
    client: InonClient,
    predictor: Predictor,
    served_model: Path,
    ycb_root: Path,
    tmp_path: Path,
) -> None:
    pre, post = scans_of(full_trial)
    expected = predictor.predict(pre, post, grasped=GRASPED, target=TARGET).to_json()
    assert client.predict(pre, post, grasped=GRASPED, target=TARGET) == expected  # .npy arrays

    bag = write_bag(
        tmp_path / "trial.bag",
        [
            BagFrame(10**9, full_trial.pre_rgb, depth_millimetres(full_trial.pre_depth)),
            BagFrame(2 * 10**9, full_trial.post_rgb, depth_millimetres(full_trial.post_depth)),
        ],
    )
    by_cli = cli_predict(
        ["--model", str(served_model), "--root", str(ycb_root), "--bag", str(bag)]
        + ["--grasped", GRASPED, "--target", TARGET, "--min-confidence", "0.7"]
    )
    assert client.predict_bag(bag, grasped=GRASPED, target=TARGET, min_confidence=0.7) == by_cli


def test_concurrent_clients_get_their_own_answers(service: str, predictor: Predictor) -> None:
    cases = [random_scans(seed) for seed in range(8)]
    expected = [
        predictor.predict(pre, post, grasped=GRASPED, target=TARGET).to_json()
        for pre, post in cases
    ]
    wrong: list[int] = []

    def worker(index: int) -> None:
        with InonClient(service) as own:
            for round_ in range(10):
                case = (index + round_) % len(cases)
                pre, post = cases[case]
                if own.predict(pre, post, grasped=GRASPED, target=TARGET) != expected[case]:
                    wrong.append(case)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert wrong == []
    assert len({e["p_on"] for e in expected}) > 1  # the cases differ


def _png(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


def _jpeg(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="JPEG")
    return buffer.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _files(**replace: bytes) -> list[tuple[str, str, bytes]]:
    pre, post = random_scans(11)
    good = {}
    for which, scan in (("pre", pre), ("post", post)):
        color, depth, _, _ = encode_scan(scan)
        good[f"{which}_color"], good[f"{which}_depth"] = color, depth
    good.update(replace)
    return [(name, f"{name}.bin", data) for name, data in good.items() if data]


BAD_UPLOADS = [
    ("not an image", {}, {"pre_color": b"hello, not a picture"}, "not a PNG, JPEG or .npy"),
    (
        "depth of another size",
        {},
        {"post_depth": _npy(np.ones((40, 64), np.float32))},
        "colour is 64x48 but depth is 64x40",
    ),
    ("3-D depth", {}, {"pre_depth": _npy(np.ones((48, 64, 2), np.float32))}, "must be HxW"),
    ("unsupported size", {}, {"pre_color": b"", "pre_depth": b""}, "missing upload(s) pre_color"),
    ("huge image", {}, {"pre_color": _png(np.zeros((2000, 3000, 3), np.uint8))}, "3000x2000"),
    (
        "scans of an unsupported size",
        {},
        {
            name: data
            for name, data in zip(
                ("pre_color", "pre_depth", "post_color", "post_depth"),
                encode_scan(Scan(np.zeros((50, 50, 3), np.uint8), np.ones((50, 50), np.float32)))[
                    :2
                ]
                * 2,
                strict=True,
            )
        },
        "640x480 or 64x48",
    ),
    (
        "an 8-bit grey PNG as depth",
        {},
        {"pre_depth": _png(np.full((48, 64), 120, np.uint8))},
        "pre_depth (pre_depth.bin): an 8-bit grey image cannot hold depth in millimetres",
    ),
    (
        "a 16-bit depth PNG as colour",
        {},
        {"post_color": _png(np.full((48, 64), 700, np.uint16))},
        "post_color (post_color.bin): a 16-bit single-channel PNG is a depth map",
    ),
    (
        "a JPEG as depth",
        {},
        {"post_depth": _jpeg(np.zeros((48, 64, 3), np.uint8))},
        "post_depth (post_depth.bin): a JPEG is a colour image, not a depth map",
    ),
    (
        "a .npy declaring 100000x100000",
        {},
        {"post_depth": npy_header((100_000, 100_000))},
        "post_depth (post_depth.bin): array is 100000x100000, larger than any scan",
    ),
    (
        "a PNG declaring 20000x20000",
        {},
        {"pre_color": png_header(20_000, 20_000)},
        "pre_color (pre_color.bin): image is 20000x20000, larger than any scan",
    ),
    ("unknown object", {"target": "065-a_cup"}, {}, "unknown object name '065-a_cup'"),
    ("missing object", {"grasped": None}, {}, "grasped: missing"),
    ("confidence out of range", {"min_confidence": "0.2"}, {}, "min_confidence"),
    ("a broken bag", {}, {"bag": b"#ROSBAG V2.0\nbroken"}, "bag"),
]


@pytest.mark.parametrize(
    ("fields", "files", "message"),
    [case[1:] for case in BAD_UPLOADS],
    ids=[case[0] for case in BAD_UPLOADS],
)
def test_a_bad_upload_gets_one_clear_4xx_and_the_service_goes_on(
    fields: dict[str, str | None],
    files: dict[str, bytes],
    message: str,
    client: InonClient,
    predictor: Predictor,
) -> None:
    form = {"grasped": GRASPED, "target": TARGET, **fields}
    body, content_type = multipart_body(
        {k: v for k, v in form.items() if v is not None}, _files(**files)
    )
    if "bag" in files:
        body, content_type = multipart_body(
            {"grasped": GRASPED, "target": TARGET}, [("bag", "trial.bag", files["bag"])]
        )
    status, data = client.predict_multipart(body, content_type)
    answer = json.loads(data)
    assert 400 <= status < 500, answer
    assert set(answer) == {"error", "status"} and answer["status"] == status
    assert message in answer["error"] and "\n" not in answer["error"]
    assert client.health()["status"] == "ok"
    pre, post = random_scans(3)
    expected = predictor.predict(pre, post, grasped=GRASPED, target=TARGET).to_json()
    assert client.predict(pre, post, grasped=GRASPED, target=TARGET) == expected


def test_a_non_finite_answer_is_refused_never_returned(served_model: Path, ycb_root: Path) -> None:
    """A model that answers NaN (here: its output bias set to NaN) gets a 4xx naming the problem,
    never `"p_on": NaN` (which is not even JSON)."""
    broken = Predictor.load(served_model, root=ycb_root)
    with torch.no_grad():
        list(broken.saved.models["on"].parameters())[-1].fill_(float("nan"))  # the output bias
    with running(create_app(broken, model_dir=served_model)) as url, InonClient(url) as own:
        pre, post = random_scans(9)
        with pytest.raises(ServiceError, match="non-finite P\\(on\\)") as refused:
            own.predict(pre, post, grasped=GRASPED, target=TARGET)
        assert refused.value.status == 422 and "\n" not in refused.value.message
        assert own.health()["status"] == "ok"


def test_uploads_over_the_limit_are_refused_before_they_are_read(client: InonClient) -> None:
    big = b"\0" * (9 * 1024 * 1024)  # the fixture's limit is 8 MiB
    body, content_type = multipart_body(
        {"grasped": GRASPED, "target": TARGET}, [("bag", "big.bag", big)]
    )
    status, data = client.predict_multipart(body, content_type)
    assert status == 413 and "upload limit of 8388608 bytes" in json.loads(data)["error"]
    # Without a Content-Length (chunked), the limit holds while the body arrives.
    import http.client

    connection = http.client.HTTPConnection(client.url.split("//")[1])
    connection.putrequest("POST", "/v1/predict")
    connection.putheader("Content-Type", content_type)
    connection.putheader("Transfer-Encoding", "chunked")
    connection.endheaders()
    for start in range(0, len(body), 1 << 20):
        chunk = body[start : start + (1 << 20)]
        try:
            connection.send(f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n")
        except (BrokenPipeError, ConnectionResetError):
            break
    else:
        connection.send(b"0\r\n\r\n")
    response = connection.getresponse()
    assert response.status == 413
    connection.close()
    assert client.health()["status"] == "ok"


def test_the_token_is_checked_on_every_request_but_health(
    predictor: Predictor, served_model: Path
) -> None:
    app = create_app(predictor, model_dir=served_model, token=TOKEN)
    with running(app) as url:
        anonymous = InonClient(url)
        assert anonymous.health()["status"] == "ok"
        for call in (anonymous.model_card, anonymous.objects, anonymous.metrics):
            with pytest.raises(ServiceError, match="401.*access token") as refused:
                call()
            assert refused.value.status == 401
        with pytest.raises(ServiceError, match="401"):
            InonClient(url, token="wrong-token-of-enough-length").model_card()
        status, _ = anonymous.request("GET", "/")  # the page too
        assert status == 401
        with InonClient(url, token=TOKEN) as allowed:
            pre, post = random_scans(5)
            assert allowed.predict(pre, post, grasped=GRASPED, target=TARGET)["p_on"] > 0
            assert allowed.model_card()["row"] == "Ego+L+V"
        # A browser sends the token as the password of HTTP Basic.
        status, page = anonymous.request(
            "GET", "/", headers={"Authorization": basic_auth_header(TOKEN)}
        )
        assert status == 200 and b"<html" in page


def saved_relations(model: Path) -> dict[str, dict[str, Any]]:
    """The per-relation records of the model folder's training summary, read from disk."""
    summary = json.loads((model / "training_summary.json").read_text())
    relations: dict[str, dict[str, Any]] = summary["relations"]
    return relations


def saved_calibrated(model: Path) -> bool:
    """Whether training fitted a temperature on dev for every relation."""
    return all(
        r["calibration"]["fitted_on"] == "dev trials" for r in saved_relations(model).values()
    )


def test_model_card_says_what_is_served(client: InonClient, served_model: Path) -> None:
    card = client.model_card()
    assert card["row"] == "Ego+L+V"
    assert card["calibrated"] is saved_calibrated(served_model)
    assert card["encoders"] == {"vision": "efficientnet-lite0/full", "language": "glove-6b-50d"}
    for relation in ("in", "on"):
        info = card["relations"][relation]
        assert 0.0 <= info["test_accuracy"] <= 1.0 and info["best_epoch"] in (0, 1)
        assert info["calibration"]["temperature"] > 0
        calibration = saved_relations(served_model)[relation]["calibration"]
        assert info["calibration"]["fitted_on"] == calibration["fitted_on"]
        # A temperature that did not fit on dev (at its clamp, or a one-class dev) is not
        # applied, and the card says why.
        assert info["calibration"]["fitted_on"] == "dev trials" or info["calibration"]["note"]
    assert card["training"]["labels"] == "robot" and card["objects"] == 90
    names = {o["name"] for o in client.objects()}
    assert {GRASPED, TARGET} <= names and len(names) == 90


def test_metrics_count_requests_and_latency_in_prometheus_format(
    predictor: Predictor, served_model: Path
) -> None:
    with running(create_app(predictor, model_dir=served_model)) as url, InonClient(url) as fresh:
        pre, post = random_scans(7)
        for _ in range(3):
            fresh.predict(pre, post, grasped=GRASPED, target=TARGET)
        with pytest.raises(ServiceError):
            fresh.predict(pre, post, grasped=GRASPED, target="nothing")
        families = {f.name: f for f in text_string_to_metric_families(fresh.metrics())}
    counts = {
        (s.labels["route"], s.labels["status"]): s.value
        for s in families["inon_requests"].samples
        if s.name == "inon_requests_total"
    }
    assert counts[("/v1/predict", "200")] == 3 and counts[("/v1/predict", "422")] == 1
    buckets = [
        s
        for s in families["inon_request_duration_seconds"].samples
        if s.name.endswith("_count") and s.labels["route"] == "/v1/predict"
    ]
    assert buckets[0].value == 4
    answers = {s.labels["source"]: s.value for s in families["inon_answers"].samples}
    assert answers["scans"] == 3


def test_object_data_alone_answers_as_inon_predict_without_scans(
    client: InonClient, served_model: Path, ycb_root: Path
) -> None:
    common = ["--model", str(served_model), "--root", str(ycb_root)]
    for confidence in (None, 0.8):
        extra = [] if confidence is None else ["--min-confidence", str(confidence)]
        expected = cli_predict([*common, "--grasped", GRASPED, "--target", TARGET, *extra])
        answer = client.predict_objects(grasped=GRASPED, target=TARGET, min_confidence=confidence)
        assert answer == expected
    assert answer["scan_used"] is False and answer["answered_by"].startswith("object-data prior")
    with pytest.raises(ServiceError, match="422.*unknown object name 'no-such'"):
        client.predict_objects(grasped="no-such", target=TARGET)


def test_a_huge_name_is_refused_as_it_is_parsed_and_never_echoed_whole(
    client: InonClient,
) -> None:
    huge = "x" * (7 * 1024 * 1024)  # under the fixture's 8 MiB upload limit
    body, content_type = multipart_body({"grasped": huge, "target": TARGET}, _files())
    status, data = client.predict_multipart(body, content_type)
    assert status == 400 and len(data) < 1024, data[:200]
    assert "'grasped': a text field longer than 1024 bytes" in json.loads(data)["error"]
    # A JSON body of object data is small: refused by its size, before it is parsed.
    status, data = client.request(
        "POST",
        "/v1/predict/objects",
        json.dumps({"grasped": huge[:100_000], "target": TARGET}).encode(),
        {"Content-Type": "application/json"},
    )
    assert status == 413 and len(data) < 1024
    status, data = client.request(
        "POST",
        "/v1/predict/objects",
        json.dumps({"grasped": huge[:5000], "target": TARGET}).encode(),
        {"Content-Type": "application/json"},
    )
    assert status == 422 and len(data) < 1024 and "at most 256 characters" in data.decode()
    # A long name that is not an object: named by a short prefix.
    with pytest.raises(ServiceError) as refused:
        client.predict_objects(grasped="y" * 250, target=TARGET)
    assert refused.value.status == 422 and len(refused.value.message) < 400
    assert "more characters" in refused.value.message
    assert client.health()["status"] == "ok"


def test_a_client_that_leaves_mid_body_is_one_log_line_and_no_500(
    predictor: Predictor, served_model: Path, caplog: pytest.LogCaptureFixture
) -> None:
    import socket
    import time

    with running(create_app(predictor, model_dir=served_model)) as url, InonClient(url) as fresh:
        host, port = url.split("//")[1].split(":")
        with caplog.at_level("INFO", logger="inon.serve"):
            with socket.create_connection((host, int(port))) as raw:
                raw.sendall(
                    b"POST /v1/predict HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n"
                    b"Content-Type: multipart/form-data; boundary=b\r\n\r\n--b\r\n"
                )
                time.sleep(0.2)  # the service is reading the body now
            deadline = time.monotonic() + 10
            while not caplog.records and time.monotonic() < deadline:
                time.sleep(0.05)
        families = {f.name: f for f in text_string_to_metric_families(fresh.metrics())}
    statuses = {
        s.labels["status"]
        for s in families["inon_requests"].samples
        if s.name == "inon_requests_total" and s.labels["route"] == "/v1/predict"
    }
    assert statuses == {"499"}
    records = [r for r in caplog.records if r.name == "inon.serve"]
    assert len(records) == 1 and records[0].exc_info is None
    assert "client closed the connection" in records[0].getMessage()
