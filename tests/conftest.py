"""Session-wide fixtures: the paper's real data (the verified mirror beside the checkout) and
the real object embeddings (computed once, cached under .cache/ in the checkout)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from inon.data import load_objects, load_robot_pairs
from inon.features import EmbeddingCache, ObjectEmbeddings, encode_objects
from inon.objects import ObjectTable
from inon.objects.catalog import Catalog, load_catalog
from inon.trials import Trial, TrialDataset
from threads import one_thread
from trialcases import pair_trial

REPO_ROOT = Path(__file__).resolve().parents[1]
MIRROR = REPO_ROOT.parent / "shared" / "ycblanguage"
TEST_CACHE = REPO_ROOT / ".cache" / "tests"


@pytest.fixture(scope="session", autouse=True)
def empty_object_registry(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Commands that read the per-user object registry read an empty one, not the user's."""
    folder = tmp_path_factory.mktemp("object-registry") / "objects"
    previous = os.environ.get("INON_OBJECTS")
    os.environ["INON_OBJECTS"] = str(folder)
    yield folder
    if previous is None:
        os.environ.pop("INON_OBJECTS", None)
    else:
        os.environ["INON_OBJECTS"] = previous


@pytest.fixture(scope="module")
def one_torch_thread() -> Iterator[None]:
    """One torch thread for a module of tiny models (`threads.one_thread`); a module asks for
    it with `pytestmark = pytest.mark.usefixtures("one_torch_thread")`."""
    with one_thread():
        yield


@pytest.fixture(scope="session")
def ycb_root() -> Path:
    """The paper's data, laid out as upstream (CI has ../shared beside the clone)."""
    if not (MIRROR / "data" / "3class_object_split.json").exists():
        pytest.fail(f"the paper's data mirror is missing: {MIRROR}")
    return MIRROR


@pytest.fixture(scope="session")
def objects(ycb_root: Path) -> ObjectTable:
    return load_objects(ycb_root)


@pytest.fixture(scope="session")
def catalog() -> Catalog:
    """The built-in simulator catalog."""
    return load_catalog()


@pytest.fixture(scope="session")
def object_names(objects: ObjectTable) -> tuple[str, ...]:
    """The paper's object names: what typed names resolve against."""
    return objects.names


@pytest.fixture(scope="session")
def embeddings(objects: ObjectTable) -> ObjectEmbeddings:
    """The default encoders' embeddings of all 90 objects."""
    return encode_objects(objects, cache=EmbeddingCache(TEST_CACHE))


@pytest.fixture(scope="session")
def embeddings_cache_root() -> Path:
    """An INON_CACHE value under which the `embeddings` fixture's vectors are cached."""
    return TEST_CACHE


@pytest.fixture
def cli_cache(monkeypatch: pytest.MonkeyPatch, embeddings_cache_root: Path) -> Path:
    """INON_CACHE set to `embeddings_cache_root` for one test: a command it runs finds the
    session's embeddings instead of encoding the objects again."""
    monkeypatch.setenv("INON_CACHE", str(embeddings_cache_root))
    return embeddings_cache_root


@pytest.fixture(scope="session")
def small_trials(
    tmp_path_factory: pytest.TempPathFactory, ycb_root: Path, objects: ObjectTable
) -> Path:
    """A pooled trial dataset: two trials of six IN Robot Pairs of every fold, each trial's
    depth change showing the robot's outcome (labels as the robot's)."""
    path = tmp_path_factory.mktemp("small-trials") / "trials"
    TrialDataset.create(path, resolution="pooled").add_many(_robot_pair_trials(ycb_root, objects))
    return path


def _robot_pair_trials(ycb_root: Path, objects: ObjectTable) -> list[Trial]:
    """Two trials of a few Robot Pairs of every fold; the depth change shows the outcome."""
    robot = load_robot_pairs(ycb_root, objects=objects)
    trials = []
    for fold in ("train", "dev", "test"):
        for index, pair in enumerate(robot.get(fold, "in")[:6]):
            for number in range(2):
                rng = np.random.default_rng(1000 * index + number)
                pre_rgb = rng.integers(80, 120, size=(48, 64, 3), dtype=np.uint8)
                pre_depth = np.full((48, 64), 0.55, np.float32)
                post_rgb, post_depth = pre_rgb.copy(), pre_depth.copy()
                post_depth[18:30, 24:40] -= 0.05 if pair.label_in else 0.09
                post_rgb[18:30, 24:40] = (180, 60, 60)
                scans = (pre_rgb, post_rgb, pre_depth, post_depth)
                trials.append(pair_trial(pair, number, scans, "test"))
    return trials
