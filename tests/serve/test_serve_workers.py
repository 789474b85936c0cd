"""`inon serve --workers 2`, a real service of two processes on 127.0.0.1: both workers answer
as the in-process predictor does, both keep their answers in one store, /v1/metrics counts the
requests of both, and an object registered while the service runs is answered for by every
worker without a restart."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from prometheus_client.parser import text_string_to_metric_families

from inon.client import InonClient, ServiceError
from inon.objects import ObjectRegistry, ObjectTable
from inon.predict import Predictor
from inon.serve.kept import KeptStore
from servecases import GRASPED, TARGET, random_scans

NEW = "my-marbles"  # registered while the service runs


def _listening_url(process: subprocess.Popen[str]) -> str:
    """The URL `inon serve` says it listens on (its first line of output)."""
    line = process.stdout.readline() if process.stdout else ""
    assert "listening on" in line, line
    return line.split("listening on ", 1)[1].strip().rstrip("/")


@contextmanager
def inon_serve(*args: str) -> Iterator[str]:
    """`inon serve ARGS --port 0` as its own process; yields its URL, stops it on exit."""
    command = [str(Path(sys.executable).parent / "inon"), "serve", "--port", "0", *args]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        url = _listening_url(process)
        # The socket listens at once; the first answer waits until a worker loaded the model.
        with InonClient(url, timeout=600) as client:
            client.health()
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            raise


def each_worker(
    url: str, ask: Callable[[InonClient], Any], deadline_s: float = 300.0
) -> dict[int, Any]:
    """`ask` on fresh connections until both workers have answered: {worker pid: answer}.

    Which worker accepts a connection is the kernel's choice, and a worker still loading the
    model accepts none: so this tries until a deadline, not a number of times (200 quick
    connections once all went to the first worker while the second was still loading)."""
    answers: dict[int, Any] = {}
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        with InonClient(url) as client:
            worker = client.health()["worker"]  # one kept connection: one worker
            if worker not in answers:
                answers[worker] = ask(client)
        if len(answers) == 2:
            return answers
        time.sleep(0.02)  # lets the other worker's loop reach its accept
    raise AssertionError(f"only workers {sorted(answers)} answered in {deadline_s:.0f} s")


def test_two_workers_answer_count_and_follow_the_registry(
    served_model: Path,
    ycb_root: Path,
    predictor: Predictor,
    objects: ObjectTable,
    tmp_path: Path,
) -> None:
    registry = ObjectRegistry.open(tmp_path / "objects", create=True)
    common = ["--model", str(served_model), "--root", str(ycb_root), "--no-samples"]
    common += ["--keep", str(tmp_path / "kept")]
    kept: list[str] = []

    def predict(client: InonClient) -> dict[str, Any]:
        answer = client.predict(pre, post, grasped=GRASPED, target=TARGET)
        kept.append(answer.pop("kept"))
        return answer

    with inon_serve(*common, "--registry", str(registry.path), "--workers", "2") as url:
        pre, post = random_scans(4)
        expected = predictor.predict(pre, post, grasped=GRASPED, target=TARGET).to_json()
        answers = each_worker(url, predict)
        assert list(answers.values()) == [expected, expected]
        predictions = 0
        for _ in range(10):  # on fresh connections: spread over the workers
            with InonClient(url) as client:
                assert predict(client) == expected
            predictions += 1
        with KeptStore(tmp_path / "kept") as store:  # both workers wrote the one store
            assert {a.id for a in store.newest(100)} == set(kept)
            assert len(kept) == len(answers) + predictions
            assert {a.scans.rsplit("-w", 1)[1] for a in store.newest(100)} == {
                f"{pid}.scans" for pid in answers
            }
            assert store.verify().ok
        with InonClient(url) as client:
            families = {f.name: f for f in text_string_to_metric_families(client.metrics())}
        counts = {
            (s.labels["route"], s.labels["status"]): s.value
            for s in families["inon_requests"].samples
            if s.name == "inon_requests_total"
        }
        assert counts[("/v1/predict", "200")] == len(answers) + predictions
        answered = {s.labels["source"]: s.value for s in families["inon_answers"].samples}
        assert answered["scans"] == len(answers) + predictions

        with InonClient(url) as client, pytest.raises(ServiceError, match=f"'{NEW}'"):
            client.predict_objects(grasped=NEW, target=TARGET)
        marbles = objects.resolve(GRASPED)
        registry.add(
            NEW,
            photos=list(marbles.image_paths),
            descriptions=[" ".join(tokens) for tokens in marbles.expressions],
            paper=objects,
        )
        fresh = Predictor.load(served_model, root=ycb_root, registry=registry)
        expected_new = fresh.answer(fresh.predict_prior(grasped=NEW, target=TARGET))
        answers = each_worker(
            url, lambda client: client.predict_objects(grasped=NEW, target=TARGET)
        )
        assert list(answers.values()) == [expected_new, expected_new]
        assert expected_new["grasped"] == NEW
        names = each_worker(url, lambda client: {o["name"] for o in client.objects()})
        assert all(NEW in listed for listed in names.values())

        registry.remove(NEW)
        refused = each_worker(url, _refusal(NEW))
        assert set(refused.values()) == {422}


def _refusal(name: str) -> Callable[[InonClient], int]:
    def ask(client: InonClient) -> int:
        with pytest.raises(ServiceError) as error:
            client.predict_objects(grasped=name, target=TARGET)
        return error.value.status

    return ask


def test_two_workers_log_each_request_and_a_ctrl_c_ends_with_one_line_and_130(
    served_model: Path, ycb_root: Path
) -> None:
    import os
    import signal

    from ctrlc import sigint_default

    command = [str(Path(sys.executable).parent / "inon"), "serve", "--port", "0"]
    command += ["--model", str(served_model), "--root", str(ycb_root), "--no-keep", "--no-samples"]
    process = subprocess.Popen(
        [*command, "--workers", "2", "--access-log"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=sigint_default,
    )
    try:
        url = _listening_url(process)
        with InonClient(url, timeout=600) as client:
            client.health()
            client.health()
        time.sleep(0.5)
        os.killpg(process.pid, signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and stderr.rstrip().endswith("inon: interrupted")
    assert stdout.count('"GET /v1/health HTTP/1.1" 200') == 2, stdout[-2000:]
