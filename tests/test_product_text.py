"""The product speaks of itself alone: no development history in any tracked text file (code,
comments, docs, CLI output, test names, kept results): no numbered sittings of the work, no
team roles, no log of decisions, no tracker numbers, no development machine's paths."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BINARY = (".png", ".jpg", ".jpeg", ".npz", ".npy", ".safetensors", ".bag", ".db3", ".mcap")
ORDINAL = (
    "first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|"
    "this|last|earlier|next|previous|later"
)
# Each pattern is written in pieces so that this file does not match itself.
PATTERNS = {
    "a development session": re.compile(rf"\b(?:{ORDINAL})\s+" + "sess" + r"ions?\b", re.I),
    "a team role": re.compile(r"\b" + "engin" + r"eers?\b", re.I),
    "a log of decisions": re.compile(r"\bdecisions?\s+" + "l" + r"og\b", re.I),
    "an issue number": re.compile(r"\b" + "iss" + r"ue[\s_-]?#?\d+", re.I),
    "a scratch worktree path": re.compile("/tmp" + "/wt"),
    "a development machine's path": re.compile("/wo" + "rk/"),
}


def _tracked_text_files() -> list[Path]:
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True
    ).stdout.split(b"\0")
    files = [REPO / name.decode() for name in listed if name]
    return [f for f in files if f.suffix.lower() not in BINARY and f.is_file()]


def history_hits(path: Path) -> list[str]:
    """'file:line: what' for every history word in one text file (none for a binary one)."""
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return []
    hits = []
    for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
        for what, pattern in PATTERNS.items():
            found = pattern.search(line)
            if found:
                name = path.relative_to(REPO) if path.is_relative_to(REPO) else path
                hits.append(f"{name}:{number}: {what} ({found.group(0)!r})")
    return hits


def test_no_tracked_file_speaks_of_the_projects_history() -> None:
    files = _tracked_text_files()
    assert len(files) > 100  # the tree was listed
    hits = [hit for path in files for hit in history_hits(path)]
    assert not hits, "history in the product's text:\n" + "\n".join(hits)


def test_the_scan_finds_each_kind_and_spares_ordinary_words(tmp_path: Path) -> None:
    bad = tmp_path / "bad.md"
    words = [
        "chosen in the third " + "session",
        "as the engin" + "eers agreed",
        "see the decisions " + "log",
        "fixes iss" + "ue 21",
        "docs/iss" + "ue15/x.json",
        "ran in /tmp" + "/wt10ex",
        "cd /wo" + "rk/main",
    ]
    bad.write_text("\n".join(words) + "\n")
    found = history_hits(bad)
    assert [hit.split(": ", 1)[0] for hit in found] == [f"{bad}:{n}" for n in range(1, 8)]
    fine = tmp_path / "fine.py"
    fine.write_text(
        "subprocess.Popen(cmd, start_new_session=True)\n"
        '@pytest.fixture(scope="session")\n'
        "an HTTP session keeps its connection\n"
        "the engine of the simulator; a tissue 2 cm thick\n"
    )
    assert history_hits(fine) == []
    binary = tmp_path / "x.dat"
    binary.write_bytes(b"\0third " + b"session")
    assert history_hits(binary) == []
