"""`inon serve` under load, over loopback: latency p50 / p99 and throughput at 1, 8 and 32
concurrent clients, for 64x48 and 640x480 scans; the server's CPU use (both cores busy = 200%).

Starts `inon serve` as its own process on 127.0.0.1 (any free port) with a model folder
(--model, or a freshly initialised M_ego+obj with the real object embeddings: the same work per
request as a trained one). Each client is a thread of a client process (several processes, so
the clients' own Python does not serialise on one GIL) holding one keep-alive connection and
posting a ready-made multipart body (colour and depth as .npy, `inon.client`'s default) with
`inon.client.InonClient`. Every answer is checked (status 200, the expected P(on)). Bounded:
each level stops after --requests requests or --seconds seconds, whichever comes first.

Besides latency and throughput it prints the CPU time per request of the server (all its
processes) and of the clients: on a machine shared with other work the latencies are upper
bounds, while these two say what a request costs, whatever else ran.

    .venv/bin/python benchmarks/bench_serve.py [--model DIR] [--root DIR] [--levels 1 8 32]
        [--workers N] [--max-batch N] [--keep off|on|compare] [--rounds N]

--keep: the service keeps nothing (off, the default here), keeps every answer in a fresh
folder (on), or both, alternately, --rounds times each (compare: the cost of keeping, each
round on a fresh service; the summary gives the median over rounds of each level's p50).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from inon.client import InonClient, encode_scan, multipart_body
from inon.predict import Scan

GRASPED, TARGET = "063-f_marbles", "065-a_cups"
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def fresh_model(folder: Path, root: Path | None) -> Path:
    """An M_ego+obj folder (IN and ON) with the real object embeddings, weights untrained."""
    from inon.data import load_objects
    from inon.features.objects import encode_objects
    from inon.models.ego import EgoConfig, build_ego_model
    from inon.predict import save_predictor

    embeddings = encode_objects(load_objects(root))
    config = EgoConfig(
        object_data=True,
        vision_dim=embeddings.vision.shape[1],
        language_dim=embeddings.language.shape[1],
    )
    models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
    return save_predictor(folder / "model", models, embeddings=embeddings)


@contextmanager
def serving(model: Path, root: Path | None, *extra: str) -> Iterator[tuple[str, int]]:
    """`inon serve` in its own process: yields (url, pid); stopped on exit."""
    command = [str(Path(sys.executable).parent / "inon"), "serve", "--model", str(model)]
    command += ["--port", "0", *(["--root", str(root)] if root else []), *extra]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline() if process.stdout else ""
        if "listening on" not in line:
            raise RuntimeError(f"inon serve did not start: {line!r}")
        url = line.split("listening on ", 1)[1].strip().rstrip("/")
        with InonClient(url, timeout=600) as client:
            client.health()  # with workers: waits until one has loaded the model
        yield url, process.pid
    finally:
        process.terminate()
        process.wait(timeout=30)


def family(pid: int) -> list[int]:
    """A process and its descendants (`inon serve --workers N`: the supervisor and workers)."""
    pids = [pid]
    for task in Path(f"/proc/{pid}/task").iterdir():
        children = (task / "children").read_text().split()
        for child in children:
            pids += family(int(child))
    return pids


def cpu_by_process(pid: int) -> dict[int, float]:
    """User + system CPU seconds so far of a process and of each of its descendants."""
    out = {}
    for member in family(pid):
        fields = Path(f"/proc/{member}/stat").read_text().rsplit(")", 1)[1].split()
        out[member] = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    return out


def rss_mib(pid: int) -> float:
    """Resident memory of a process and its child processes."""
    total = 0.0
    for member in family(pid):
        for line in Path(f"/proc/{member}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1]) / 1024
    return total


def scans(size: str, seed: int = 0) -> tuple[Scan, Scan]:
    width, height = (int(v) for v in size.split("x"))
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        depth = rng.uniform(0.45, 0.9, size=(height, width)).astype(np.float32)
        depth[rng.random((height, width)) < 0.05] = np.nan  # missing returns, as a sensor's
        out.append(Scan(rng.integers(0, 256, (height, width, 3), dtype=np.uint8), depth))
    return out[0], out[1]


def request_body(pre: Scan, post: Scan) -> tuple[bytes, str]:
    files = []
    for which, scan in (("pre", pre), ("post", post)):
        color, depth, color_name, depth_name = encode_scan(scan)
        files += [(f"{which}_color", color_name, color), (f"{which}_depth", depth_name, depth)]
    return multipart_body({"grasped": GRASPED, "target": TARGET}, files)


def _client_process(
    url: str,
    body: bytes,
    content_type: str,
    expected_p_on: float,
    threads: int,
    requests: int,
    deadline: float,
    results: Any,
) -> None:
    """`threads` clients; each sends until the shared count or the deadline is reached."""
    latencies: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()
    remaining = [requests]
    cpu_before = time.process_time()

    def client_loop() -> None:
        with InonClient(url) as client:
            while True:
                with lock:
                    if remaining[0] <= 0 or time.monotonic() > deadline:
                        return
                    remaining[0] -= 1
                started = time.perf_counter()
                status, data = client.predict_multipart(body, content_type)
                elapsed = time.perf_counter() - started
                with lock:
                    latencies.append(elapsed)
                    if status != 200:
                        errors.append(f"HTTP {status}: {data[:100]!r}")
                    elif json.loads(data)["p_on"] != expected_p_on:
                        errors.append("wrong answer")

    workers = [threading.Thread(target=client_loop) for _ in range(threads)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    results.put((latencies, errors, time.process_time() - cpu_before))


def run_level(
    url: str,
    pid: int,
    body: bytes,
    content_type: str,
    expected_p_on: float,
    clients: int,
    requests: int,
    seconds: float,
) -> dict[str, Any]:
    processes = min(clients, 4)
    per_process = [clients // processes + (i < clients % processes) for i in range(processes)]
    share = [requests * n // clients for n in per_process]
    context = multiprocessing.get_context("fork")
    results = context.Queue()
    cpu_before, started = cpu_by_process(pid), time.perf_counter()
    deadline = time.monotonic() + seconds
    workers = [
        context.Process(
            target=_client_process,
            args=(url, body, content_type, expected_p_on, n, s, deadline, results),
        )
        for n, s in zip(per_process, share, strict=True)
    ]
    for worker in workers:
        worker.start()
    latencies: list[float] = []
    errors: list[str] = []
    client_cpu = 0.0
    for _ in workers:
        got_latencies, got_errors, got_cpu = results.get()
        latencies += got_latencies
        errors += got_errors
        client_cpu += got_cpu
    for worker in workers:
        worker.join()
    wall = time.perf_counter() - started
    cpu_after = cpu_by_process(pid)
    used = {p: cpu_after[p] - cpu_before.get(p, 0.0) for p in cpu_after if p != pid}
    cpu = sum(cpu_after.values()) - sum(cpu_before.values())
    # With --workers N: how the work split between the worker processes (uneven when one
    # worker accepted most of the connections).
    shares = sorted((100 * u / max(cpu, 1e-9) for u in used.values()), reverse=True)
    split = "/".join(f"{share:.0f}" for share in shares if share >= 1)
    ordered = sorted(latencies)
    return {
        "requests": len(latencies),
        "errors": len(errors),
        "p50_ms": 1000 * statistics.median(ordered),
        "p99_ms": 1000 * ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))],
        "throughput_rps": len(latencies) / wall,
        "server_cpu_percent": 100 * cpu / wall,
        "server_cpu_ms": 1000 * cpu / max(1, len(latencies)),
        "client_cpu_ms": 1000 * client_cpu / max(1, len(latencies)),
        "worker_split": split or "100",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, help="model folder (default: a fresh one)")
    parser.add_argument("--root", type=Path, default=None, help="the paper's data directory")
    parser.add_argument("--levels", type=int, nargs="*", default=[1, 8, 32])
    parser.add_argument("--sizes", nargs="*", default=["64x48", "640x480"])
    parser.add_argument("--requests", type=int, default=2000, help="per level, at most")
    parser.add_argument("--seconds", type=float, default=15.0, help="per level, at most")
    parser.add_argument("--workers", type=int, default=1, help="inon serve --workers N")
    parser.add_argument("--max-batch", type=int, default=16, help="inon serve --max-batch N")
    parser.add_argument("--keep", choices=["off", "on", "compare"], default="off")
    parser.add_argument("--rounds", type=int, default=3, help="with --keep compare")
    args = parser.parse_args()

    from inon.predict import Predictor

    with tempfile.TemporaryDirectory(prefix="inon-bench-serve-") as folder:
        model = args.model or fresh_model(Path(folder), args.root)
        predictor = Predictor.load(model, root=args.root)
        print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
        extra = ["--workers", str(args.workers), "--max-batch", str(args.max_batch)]
        modes = {"off": ["off"], "on": ["on"], "compare": ["off", "on"] * args.rounds}
        p50s: dict[tuple[str, str, int], list[float]] = {}
        cpus: dict[tuple[str, str, int], list[float]] = {}
        for number, mode in enumerate(modes[args.keep]):
            keep = ["--no-keep"] if mode == "off" else ["--keep", f"{folder}/kept-{number}"]
            rows = measure(model, args, predictor, [*extra, *keep], f"keep {mode}")
            for (size, clients), row in rows.items():
                p50s.setdefault((mode, size, clients), []).append(row["p50_ms"])
                cpus.setdefault((mode, size, clients), []).append(row["server_cpu_ms"])
        if args.keep == "compare":
            keep_cost(Path(folder) / "kept-alone", args.sizes)
            print("keeping's cost: medians over rounds of each level's p50 and server CPU (ms)")
            for size in args.sizes:
                for clients in args.levels:
                    key_off, key_on = ("off", size, clients), ("on", size, clients)
                    off, on = statistics.median(p50s[key_off]), statistics.median(p50s[key_on])
                    cpu_off, cpu_on = (
                        statistics.median(cpus[key_off]),
                        statistics.median(cpus[key_on]),
                    )
                    print(
                        f"{size:>8s} {clients:3d} clients: p50 off {off:6.2f} on {on:6.2f} "
                        f"added {on - off:+6.2f}; server CPU/request off {cpu_off:5.2f} on "
                        f"{cpu_on:5.2f} added {cpu_on - cpu_off:+5.2f}",
                        flush=True,
                    )
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


def keep_cost(folder: Path, sizes: list[str], answers: int = 500) -> None:
    """What keeping one answer costs by itself, in this process: `KeptStore.keep` of the
    bench's scans (file written and renamed, record committed), p50 and p99."""
    from inon.serve.kept import KeptStore
    from inon.serve.kept_scans import KeptScans

    with KeptStore(folder) as store:
        for size in sizes:
            pre, post = scans(size)
            kept = KeptScans(pre.rgb, pre.depth, post.rgb, post.depth)
            times = []
            for _ in range(answers):
                started = time.perf_counter()
                store.keep(kept, grasped=GRASPED, target=TARGET, answer={}, model="m", source="s")
                times.append(1000 * (time.perf_counter() - started))
            times.sort()
            print(
                f"KeptStore.keep alone, {size}: p50 {times[len(times) // 2]:.2f} ms, p99 "
                f"{times[int(0.99 * len(times))]:.2f} ms ({answers} answers)",
                flush=True,
            )


def measure(
    model: Path, args: argparse.Namespace, predictor: Any, extra: list[str], label: str
) -> dict[tuple[str, int], dict[str, Any]]:
    """One service (`extra`: its options), every size and level; the rows by (size, clients)."""
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    with serving(model, args.root, *extra) as (url, pid):
        print(
            f"inon serve {url} (pid {pid}, {args.workers} worker(s), max batch "
            f"{args.max_batch}, {label}), RSS {rss_mib(pid):.0f} MiB after start"
        )
        header = f"{'scans':>8s} {'clients':>7s} {'requests':>8s} {'errors':>6s} "
        header += f"{'p50 ms':>7s} {'p99 ms':>7s} {'req/s':>7s} {'server CPU':>10s} "
        print(header + f"{'CPU ms/request: server':>22s} {'clients':>7s}  workers' CPU %")
        for size in args.sizes:
            pre, post = scans(size)
            expected = predictor.predict(pre, post, grasped=GRASPED, target=TARGET).p_on
            assert expected is not None
            body, content_type = request_body(pre, post)
            # Warm-up: first requests pay for lazy imports and allocator growth.
            with InonClient(url) as client:
                for _ in range(20):
                    client.predict_multipart(body, content_type)
            for clients in args.levels:
                row = run_level(
                    url, pid, body, content_type, expected, clients, args.requests, args.seconds
                )
                rows[(size, clients)] = row
                print(
                    f"{size:>8s} {clients:7d} {row['requests']:8d} {row['errors']:6d} "
                    f"{row['p50_ms']:7.2f} {row['p99_ms']:7.2f} {row['throughput_rps']:7.0f} "
                    f"{row['server_cpu_percent']:9.0f}% {row['server_cpu_ms']:22.2f} "
                    f"{row['client_cpu_ms']:7.2f}  {row['worker_split']}",
                    flush=True,
                )
        print(f"server RSS {rss_mib(pid):.0f} MiB at the end")
    return rows


if __name__ == "__main__":
    main()
