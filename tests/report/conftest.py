"""Fixtures of the report tests: one real results folder and trial dataset per session."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from inon.data import load_all_pairs, load_robot_pairs
from inon.data.manifest import load_manifest
from inon.experiments.engine.context import ExperimentContext
from inon.features import ObjectEmbeddings
from inon.objects import ObjectTable
from reportcases import make_results, make_trials
from threads import one_thread


@pytest.fixture(scope="session")
def trials_dir(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Path:
    return make_trials(
        tmp_path_factory.mktemp("report-trials") / "trials", load_robot_pairs(ycb_root)
    )


@pytest.fixture(scope="session")
def source_results(
    tmp_path_factory: pytest.TempPathFactory,
    ycb_root: Path,
    objects: ObjectTable,
    embeddings: ObjectEmbeddings,
    trials_dir: Path,
) -> Path:
    """The experiments' results, computed once; tests build reports in copies of it."""
    with one_thread():  # tiny models
        ctx = ExperimentContext(
            objects,
            load_all_pairs(ycb_root),
            load_robot_pairs(ycb_root, objects=objects),
            embeddings,
            load_manifest().digest,
        )
        return make_results(tmp_path_factory.mktemp("report-results"), ctx, trials_dir)


@pytest.fixture
def results_dir(source_results: Path, tmp_path: Path) -> Iterator[Path]:
    """A fresh copy of the results folder (a test may build, break or trim it)."""
    copy = tmp_path / "results"
    shutil.copytree(source_results, copy)
    yield copy
