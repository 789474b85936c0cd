"""`inon data fetch` against a real HTTP server on 127.0.0.1."""

from __future__ import annotations

import hashlib
import http.server
import json
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from inon.data.fetch import fetch, verify
from inon.data.manifest import FileEntry, Manifest, load_manifest

FILES = {
    "data/a.json": b'{"a": 1}\n' * 200,
    "data/imgs/b.jpeg": bytes(range(256)) * 64,
    "src/c.csv": b"x,y\n1,2\n" * 100,
}


def _manifest(base_url: str, files: dict[str, bytes]) -> Manifest:
    entries = tuple(
        FileEntry(path, hashlib.sha256(data).hexdigest(), len(data), "c0ffee")
        for path, data in files.items()
    )
    return Manifest("test", base_url + "/{commit}/{path}", entries, "digest")


class _Server:
    """Serves FILES under /<commit>/<path>; can corrupt, hide or cut files."""

    def __init__(self) -> None:
        self.content = dict(FILES)
        self.missing: set[str] = set()
        self.drop_first: dict[str, int] = {}  # path -> how many requests to cut mid-file
        self.requests: list[str] = []
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def do_GET(self) -> None:
                path = self.path.split("/", 2)[2]
                server.requests.append(path)
                if path in server.missing or path not in server.content:
                    self.send_error(404)
                    return
                data = server.content[path]
                self.send_response(200)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                if server.drop_first.get(path, 0) > 0:
                    server.drop_first[path] -= 1
                    self.wfile.write(data[: len(data) // 2])
                    self.wfile.flush()
                    self.connection.shutdown(2)  # the connection drops mid-file
                    return
                self.wfile.write(data)

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture()
def server() -> Iterator[_Server]:
    s = _Server()
    yield s
    s.close()


def test_downloads_and_verifies_every_file(server: _Server, tmp_path: Path) -> None:
    manifest = _manifest(server.url, FILES)
    report = fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    assert report.ok and sorted(report.installed) == sorted(FILES)
    for path, data in FILES.items():
        assert (tmp_path / path).read_bytes() == data
    assert verify(tmp_path, manifest) == []


def test_second_fetch_skips_verified_files(server: _Server, tmp_path: Path) -> None:
    manifest = _manifest(server.url, FILES)
    fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    server.requests.clear()
    report = fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    assert report.installed == [] and sorted(report.already_verified) == sorted(FILES)
    assert server.requests == []


def test_corrupted_file_is_reported_and_not_installed(server: _Server, tmp_path: Path) -> None:
    manifest = _manifest(server.url, FILES)
    data = bytearray(FILES["data/a.json"])
    data[10] ^= 0xFF  # same size, other bytes
    server.content["data/a.json"] = bytes(data)
    report = fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    assert [p for p, _ in report.failed] == ["data/a.json"]
    assert "sha256" in report.failed[0][1]
    assert not (tmp_path / "data/a.json").exists()
    assert not list((tmp_path / "data").glob(".a.json.*")), "no temporary file is left behind"
    assert (tmp_path / "src/c.csv").read_bytes() == FILES["src/c.csv"]  # the rest goes on


def test_missing_file_is_reported(server: _Server, tmp_path: Path) -> None:
    server.missing.add("src/c.csv")
    report = fetch(tmp_path, manifest=_manifest(server.url, FILES), backoff_s=0.01)
    assert [p for p, _ in report.failed] == ["src/c.csv"]
    assert "404" in report.failed[0][1]
    assert not (tmp_path / "src/c.csv").exists()


def test_dropped_connection_is_retried(server: _Server, tmp_path: Path) -> None:
    server.drop_first["data/imgs/b.jpeg"] = 2
    report = fetch(tmp_path, manifest=_manifest(server.url, FILES), retries=3, backoff_s=0.01)
    assert report.ok
    assert (tmp_path / "data/imgs/b.jpeg").read_bytes() == FILES["data/imgs/b.jpeg"]
    assert server.requests.count("data/imgs/b.jpeg") == 3


def test_connection_that_always_drops_fails_after_retries(server: _Server, tmp_path: Path) -> None:
    server.drop_first["data/imgs/b.jpeg"] = 100
    report = fetch(tmp_path, manifest=_manifest(server.url, FILES), retries=2, backoff_s=0.01)
    assert [p for p, _ in report.failed] == ["data/imgs/b.jpeg"]
    assert "3 attempts" in report.failed[0][1]
    assert server.requests.count("data/imgs/b.jpeg") == 3
    assert not (tmp_path / "data/imgs/b.jpeg").exists()


def test_file_corrupted_after_install_is_found_and_replaced(
    server: _Server, tmp_path: Path
) -> None:
    manifest = _manifest(server.url, FILES)
    fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    (tmp_path / "src/c.csv").write_bytes(b"tampered")
    assert [p for p, _ in verify(tmp_path, manifest)] == ["src/c.csv"]
    report = fetch(tmp_path, manifest=manifest, backoff_s=0.01)
    assert report.installed == ["src/c.csv"]


def test_shipped_manifest_matches_the_mirror(ycb_root: Path, tmp_path: Path) -> None:
    """The package's manifest verifies against the real mirror, copied file by file."""
    shipped = load_manifest()
    assert json.loads((ycb_root / "MANIFEST.json").read_text())["files"][0]["path"] == (
        shipped.files[0].path
    )
    report = fetch(tmp_path, mirror=ycb_root, manifest=shipped)
    assert report.ok and len(report.installed) == len(shipped.files)


def test_mirror_missing_a_file(tmp_path: Path) -> None:
    mirror = tmp_path / "mirror"
    for path, data in FILES.items():
        if path != "src/c.csv":
            (mirror / path).parent.mkdir(parents=True, exist_ok=True)
            (mirror / path).write_bytes(data)
    report = fetch(tmp_path / "out", mirror=mirror, manifest=_manifest("http://unused", FILES))
    assert [p for p, _ in report.failed] == ["src/c.csv"]
    assert "not found in mirror" in report.failed[0][1]


def test_atomic_writes_get_the_usual_file_mode(tmp_path: Path) -> None:
    import os
    import stat

    from inon._io import write_text

    write_text(tmp_path / "x.txt", "hello")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "x.txt").stat().st_mode) == 0o666 & ~mask
