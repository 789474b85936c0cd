"""Kept answers (`inon.serve.kept`): a real SQLite store in WAL mode with its scan files; the
size cap never drops a labelled answer; `inon kept verify` finds damage and orphans; a writer
killed with SIGKILL at random moments loses at most the answer it was writing; and the service
keeps what it answers and lets the review endpoints label it behind its token."""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.client import InonClient, ServiceError
from inon.predict import Predictor
from inon.serve.app import create_app
from inon.serve.errors import KeptError
from inon.serve.keeper import Keeper
from inon.serve.kept import DB_NAME, KeptStore
from inon.serve.kept_scans import KeptScans
from servecases import GRASPED, TARGET, TOKEN, random_scans, running


def scans(seed: int, height: int = 48, width: int = 64) -> KeptScans:
    pre, post = random_scans(seed, height, width)
    return KeptScans(pre.rgb, pre.depth, post.rgb, post.depth)


def keep_one(store: KeptStore, seed: int = 0, **extra: object) -> str:
    return store.keep(
        scans(seed),
        grasped=GRASPED,
        target=TARGET,
        answer={"p_in": 0.25, "p_on": 0.75, "grasped": GRASPED, "target": TARGET},
        model="sha256:test",
        source="scans",
        **extra,  # type: ignore[arg-type]
    )


def test_an_answer_is_kept_with_its_scans_in_a_wal_store(tmp_path: Path) -> None:
    with KeptStore(tmp_path / "kept") as store:
        first = keep_one(store, 1, target_location={"box": [10, 5, 30, 25]})
        second = keep_one(store, 2)
        newest = store.newest()
        assert [a.id for a in newest] == [second, first]
        kept = store.get(first)
        assert kept.target_location == {"box": [10, 5, 30, 25]}
        assert store.get(second).target_location is None
        assert kept.answer["p_on"] == 0.75 and kept.model == "sha256:test"
        back = store.scans(kept)
        expected = scans(1)
        for name in ("pre_rgb", "post_rgb"):
            np.testing.assert_array_equal(getattr(back, name), getattr(expected, name))
        for name in ("pre_depth", "post_depth"):  # NaN stays NaN
            np.testing.assert_array_equal(getattr(back, name), getattr(expected, name))
        assert store.verify().ok and store.verify().orphans == []
    with sqlite3.connect(tmp_path / "kept" / DB_NAME) as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_full_size_scans_are_kept_and_read_back(tmp_path: Path) -> None:
    with KeptStore(tmp_path / "kept") as store:
        big = scans(3, 480, 640)
        answer_id = store.keep(
            big, grasped=GRASPED, target=TARGET, answer={}, model="m", source="bag"
        )
        kept = store.get(answer_id)
        np.testing.assert_array_equal(store.scans(kept).post_depth, big.post_depth)
        assert (kept.width, kept.height) == (640, 480)


def test_labels_are_written_and_cleared(tmp_path: Path) -> None:
    with KeptStore(tmp_path / "kept") as store:
        answer_id = keep_one(store)
        assert store.label(answer_id, label_in=True).label_in == 1
        marked = store.label(answer_id, label_on=False)
        assert (marked.label_in, marked.label_on, marked.is_labelled) == (1, 0, True)
        assert store.label(answer_id, label_in=None).label_in is None
        assert store.label(answer_id, skipped=True).skipped
        with pytest.raises(KeptError, match="no kept answer"):
            store.label("0" * 32, label_in=True)
        with pytest.raises(KeptError, match="nothing to mark"):
            store.label(answer_id)


def test_the_size_cap_drops_the_oldest_unlabelled_never_a_labelled_one(tmp_path: Path) -> None:
    with KeptStore(tmp_path / "measure") as store:
        size = store.get(keep_one(store)).scans_bytes
    with KeptStore(tmp_path / "kept", max_bytes=int(5.5 * size)) as store:
        ids = [keep_one(store, seed) for seed in range(4)]
        store.label(ids[0], label_on=True)  # the oldest, labelled: it must stay
        store.label(ids[1], skipped=True)  # skipped is not a label: it may go
        ids += [keep_one(store, seed) for seed in range(4, 8)]
        left = {a.id for a in store.newest(100)}
        assert ids[0] in left
        assert ids[1] not in left and ids[2] not in left
        assert ids[-1] in left
        assert store.counts()["bytes"] <= 5.5 * size
        # Over the cap with labelled answers alone: they all stay.
        for answer_id in list(left):
            store.label(answer_id, label_in=False)
        more = keep_one(store, 9)
        assert left <= {a.id for a in store.newest(100)}
        assert store.verify().ok
        files = {p.name for p in (tmp_path / "kept" / "scans").rglob("*.scans")}
        assert files == {Path(a.scans).name for a in store.newest(100)}
        assert more not in left


def test_a_store_kept_by_writers_that_counted_the_total_themselves_is_upgraded(
    tmp_path: Path,
) -> None:
    """A version 1 store (no triggers: each writer added to the total) opens as version 2,
    its total still right and kept right from then on; a newer store is refused."""
    with KeptStore(tmp_path / "kept") as store:
        first = store.get(keep_one(store, 1)).scans_bytes
    db = sqlite3.connect(tmp_path / "kept" / DB_NAME)
    with db:
        db.execute("DROP TRIGGER answers_bytes_added")
        db.execute("DROP TRIGGER answers_bytes_dropped")
        db.execute("UPDATE meta SET value = 1 WHERE key = 'version'")
    db.close()
    with KeptStore(tmp_path / "kept", max_bytes=int(2.5 * first)) as store:
        assert store.counts()["bytes"] == first
        ids = [keep_one(store, seed) for seed in range(2, 5)]  # the cap drops the oldest
        kept = store.newest(100)
        assert store.counts()["bytes"] == sum(a.scans_bytes for a in kept)
        assert ids[-1] in {a.id for a in kept} and store.verify().ok
    db = sqlite3.connect(tmp_path / "kept" / DB_NAME)
    assert db.execute("SELECT value FROM meta WHERE key = 'version'").fetchone()[0] == 2
    with db:
        db.execute("UPDATE meta SET value = 3 WHERE key = 'version'")
    db.close()
    with pytest.raises(KeptError, match="newer inon"):
        KeptStore(tmp_path / "kept")


def test_verify_reports_missing_and_damaged_files_and_orphans(tmp_path: Path) -> None:
    folder = tmp_path / "kept"
    with KeptStore(folder) as store:
        gone, damaged, fine = (keep_one(store, seed) for seed in range(3))
        (folder / store.get(gone).scans).unlink()
        path = folder / store.get(damaged).scans
        data = bytearray(path.read_bytes())
        data[-1] ^= 0xFF
        path.write_bytes(bytes(data))
        orphan = folder / "scans" / "ab" / f"{'ab' * 16}-w{os.getpid()}.scans"
        orphan.parent.mkdir(exist_ok=True)
        orphan.write_bytes(b"left by a writer cut off")
        report = store.verify()
    assert not report.ok
    text = "\n".join(report.lines())
    assert f"answer {gone}" in text and "is gone" in text
    assert f"answer {damaged}" in text and "differs from its record" in text
    assert fine not in text
    assert report.orphans == [f"scans/ab/{orphan.name}"]

    result = CliRunner().invoke(inon_cli, ["kept", "verify", str(folder)])
    assert result.exit_code == 1
    assert "2 problem(s)" in result.output and "orphan" in result.output
    result = CliRunner().invoke(inon_cli, ["kept", "verify", str(tmp_path / "none")])
    assert result.exit_code == 1 and "no kept answers here" in result.output


def test_orphans_of_a_dead_writer_are_removed_when_a_store_opens(tmp_path: Path) -> None:
    folder = tmp_path / "kept"
    with KeptStore(folder) as store:
        kept = keep_one(store)
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        text=True,
        capture_output=True,
        check=True,
    )
    dead_pid = int(dead.stdout)
    left = folder / "scans" / "cd" / f"{'cd' * 16}-w{dead_pid}.scans"
    temporary = folder / "scans" / "cd" / f".{'ef' * 16}-w{dead_pid}.scans.tmp"
    live = folder / "scans" / "cd" / f"{'01' * 16}-w{os.getpid()}.scans"
    left.parent.mkdir()
    for path in (left, temporary, live):
        path.write_bytes(b"x")
    with KeptStore(folder) as store:
        assert not left.exists() and not temporary.exists()
        assert live.exists()  # a live writer's file may be about to be committed
        assert store.get(kept)
        assert store.verify().orphans == [f"scans/cd/{live.name}"]


WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from inon.serve.kept import KeptScans, KeptStore

    store = KeptStore(sys.argv[1], max_bytes=int(sys.argv[2]))
    rng = np.random.default_rng(int(sys.argv[3]))
    number = 0
    while True:
        rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        depth = rng.uniform(0.4, 0.9, (48, 64)).astype(np.float32)
        answer_id = store.keep(KeptScans(rgb, depth, rgb, depth), grasped="a", target="b",
                               answer={"p_on": 0.5}, model="m", source="scans")
        print("kept", answer_id, flush=True)
        number += 1
        # Labelled answers are never dropped: a few per writer, so that they alone stay
        # under the cap and the cap keeps dropping the oldest unlabelled ones.
        if number % 3 == 0 and number <= 24:
            store.label(answer_id, label_on=True)
            print("labelled", answer_id, flush=True)
    """
)


def test_a_writer_killed_at_random_moments_loses_only_the_answer_in_flight(
    tmp_path: Path,
) -> None:
    """SIGKILL at random moments of a writer that keeps and labels answers as fast as it can,
    over a size cap: every answer it was told was kept is there (or was dropped by the cap,
    never a labelled one), every record's file is whole, and no orphan is left once the store
    is opened again."""
    folder = tmp_path / "kept"
    cap = 6_000_000  # about 140 answers
    rng = random.Random(5)
    kept_ids: list[str] = []
    labelled_ids: list[str] = []
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    for kill in range(6):
        writer = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(folder), str(cap), str(kill)],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert writer.stdout is not None
        lines = [writer.stdout.readline()]  # it has started writing
        time.sleep(rng.uniform(0.0, 0.5))
        os.kill(writer.pid, signal.SIGKILL)
        lines += writer.stdout.read().splitlines()
        writer.wait()
        assert writer.returncode == -signal.SIGKILL
        for line in lines:
            what, _, answer_id = line.strip().partition(" ")
            (kept_ids if what == "kept" else labelled_ids).append(answer_id)
    with KeptStore(folder, max_bytes=cap) as store:
        report = store.verify()
        assert report.ok, report.lines()
        assert report.orphans == []  # the dead writers' leftovers went when it opened
        there = {a.id for a in store.newest(10_000)}
        labelled = {a.id for a in store.labelled()}
    assert len(kept_ids) > 10 and labelled_ids
    assert set(labelled_ids) <= labelled  # never dropped, never lost
    assert kept_ids[-1] in there  # the newest reported answer is there
    # Beyond what was reported: at most the answer each kill cut off between its commit and
    # its report.
    assert len(there - set(kept_ids)) <= 6


def test_the_service_keeps_each_answer_and_labels_it_behind_its_token(
    predictor: Predictor, served_model: Path, tmp_path: Path
) -> None:
    store = KeptStore(tmp_path / "kept")
    identity = predictor.model_name
    app = create_app(predictor, model_dir=served_model, token=TOKEN, keeper=Keeper(store, identity))
    pre, post = random_scans(7)
    expected = predictor.answer(predictor.predict(pre, post, grasped=GRASPED, target=TARGET), 0.8)
    with running(app) as url, InonClient(url, token=TOKEN) as client, InonClient(url) as anonymous:
        answer = client.predict(pre, post, grasped=GRASPED, target=TARGET, min_confidence=0.8)
        answer_id = answer.pop("kept")
        assert answer == expected
        kept = store.get(answer_id)
        assert kept.answer == expected and kept.model == identity == answer["model"]
        assert (kept.grasped, kept.target, kept.source) == (GRASPED, TARGET, "scans")
        np.testing.assert_array_equal(store.scans(kept).post_depth, post.depth)

        listed = json.loads(client._checked("/v1/kept", *client.request("GET", "/v1/kept")))
        item = listed["answers"][0]
        assert item["id"] == answer_id and item["answer"] == expected
        assert item["thumbnails"]["pre"].startswith("data:image/png;base64,")
        assert item["looked_at"] == {"target_location": None, "scan_width": 64, "scan_height": 48}
        assert listed["counts"] == {"answers": 1, "labelled": 0, "bytes": kept.scans_bytes}

        body = json.dumps({"in": False, "on": True}).encode()
        status, data = client.request(
            "POST", f"/v1/kept/{answer_id}/label", body, {"Content-Type": "application/json"}
        )
        assert status == 200 and json.loads(data)["label_on"] == 1
        assert (store.get(answer_id).label_in, store.get(answer_id).label_on) == (0, 1)
        status, data = client.request(
            "POST", "/v1/kept/nope/label", body, {"Content-Type": "application/json"}
        )
        assert status == 404
        # Without the token the data stay closed; the page itself (no data) opens.
        with pytest.raises(ServiceError) as refused:
            anonymous._get("/v1/kept")
        assert refused.value.status == 401
        status, page = anonymous.request("GET", "/review")
        assert status == 200 and b"review.js" in page
        assert anonymous.request("GET", "/review/review.js")[0] == 200
    store.close()
