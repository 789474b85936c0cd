"""The model folder (`inon.modelfolder`): replaced whole or not at all, its parts checked to
belong together, what a killed save left recovered or removed by the next save or load."""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from inon.features.objects import ObjectEmbeddings
from inon.modelfolder import leftovers, load_model_folder
from inon.modelmanifest import MANIFEST_NAME, ModelFolderError, Provenance
from inon.models.ego import EgoConfig, ModelError, build_ego_model
from inon.models.object_data import ObjectDataClassifier
from inon.predict import Prediction, Predictor, Scan, save_predictor

GRASPED, TARGET = "063-f_marbles", "065-a_cups"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _prior(embeddings: ObjectEmbeddings, seed: int) -> dict[str, ObjectDataClassifier]:
    dims = embeddings.vision.shape[1], embeddings.language.shape[1]
    torch.manual_seed(seed)
    return {r: ObjectDataClassifier(*dims).eval() for r in ("in", "on")}


def _save(folder: Path, embeddings: ObjectEmbeddings, seed: int) -> Path:
    models = {
        "in": build_ego_model(EgoConfig(), seed),
        "on": build_ego_model(EgoConfig(), seed + 1),
    }
    return save_predictor(
        folder,
        models,
        embeddings=embeddings,
        metadata={"row": "Ego", "seed": seed},
        prior=_prior(embeddings, seed),
        summary={"row": "Ego", "seed": seed},
        provenance=Provenance(command=f"train --seed {seed}", trials_sha256="ab" * 32),
    )


def _scans() -> tuple[Scan, Scan]:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 0.9, size=(2, 48, 64)).astype(np.float32)
    rgb = rng.integers(0, 256, size=(2, 48, 64, 3), dtype=np.uint8)
    return Scan(rgb[0], depth[0]), Scan(rgb[1], depth[1])


def _answer(folder: Path, ycb_root: Path) -> tuple[Prediction, Prediction]:
    predictor = Predictor.load(folder, root=ycb_root)
    pre, post = _scans()
    return (
        predictor.predict(pre, post, grasped=GRASPED, target=TARGET),
        predictor.predict_prior(grasped=GRASPED, target=TARGET),
    )


def test_the_manifest_lists_every_part_with_its_sha256(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    folder = _save(tmp_path / "model", embeddings, 1)
    manifest = json.loads((folder / MANIFEST_NAME).read_text())
    names = {p["name"] for p in manifest["parts"]}
    assert names == {p.name for p in folder.iterdir()} - {MANIFEST_NAME}
    assert {"in.safetensors", "prior-on.safetensors", "training_summary.json"} <= names
    assert manifest["format"] == "inon-model-folder" and manifest["format_version"] == 1
    assert manifest["provenance"]["command"] == "train --seed 1"
    loaded = load_model_folder(folder)
    assert loaded.training.row == "Ego" and loaded.training.seed == 1
    assert loaded.prior is not None and loaded.embeddings is not None
    scans, prior = _answer(folder, ycb_root)
    assert scans.model == prior.model == loaded.manifest.id[:12]


def test_a_save_replaces_the_folder_whole_and_leaves_nothing_beside_it(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    folder = _save(tmp_path / "model", embeddings, 1)
    first = _answer(folder, ycb_root)
    _save(folder, embeddings, 5)
    second = _answer(folder, ycb_root)
    assert first[0].p_in != second[0].p_in and first[1].p_in != second[1].p_in
    assert leftovers(folder) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["model"]
    # An Ego folder without a prior replaces one with: no prior is left behind.
    save_predictor(folder, {"on": build_ego_model(EgoConfig(), 3)})
    assert not list(folder.glob("prior-*")) and Predictor.load(folder, root=ycb_root).prior is None


def test_parts_of_another_training_are_refused(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    one, other = _save(tmp_path / "one", embeddings, 1), _save(tmp_path / "other", embeddings, 2)
    shutil.copy(other / "prior-in.safetensors", one / "prior-in.safetensors")
    with pytest.raises(ModelFolderError, match="comes from another training") as error:
        Predictor.load(one, root=ycb_root)
    assert error.value.path == one / "prior-in.safetensors"
    _save(one, embeddings, 1)  # saved again: whole
    shutil.copy(other / "training_summary.json", one / "training_summary.json")
    with pytest.raises(ModelFolderError, match="sha256 differs") as error:
        load_model_folder(one)
    assert error.value.path == one / "training_summary.json"


def test_a_stray_or_missing_part_is_refused(tmp_path: Path, embeddings: ObjectEmbeddings) -> None:
    folder = _save(tmp_path / "model", embeddings, 1)
    (folder / "in-old.safetensors").write_bytes(b"x")
    with pytest.raises(ModelFolderError, match="not a part of this model") as error:
        load_model_folder(folder)
    assert error.value.path == folder / "in-old.safetensors"
    (folder / "in-old.safetensors").unlink()
    (folder / "prior-on.safetensors").unlink()
    with pytest.raises(ModelFolderError, match="missing") as error:
        load_model_folder(folder)
    assert error.value.path == folder / "prior-on.safetensors"


def test_a_folder_saved_without_a_manifest_is_refused_with_how_to_retrain(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    folder = _save(tmp_path / "model", embeddings, 1)
    (folder / MANIFEST_NAME).unlink()
    with pytest.raises(ModelError, match="no model.json.*train-model") as error:
        Predictor.load(folder, root=ycb_root)
    assert error.value.path == folder
    _save(folder, embeddings, 1)  # such a folder is replaced by a save
    assert _answer(folder, ycb_root)


def test_a_save_never_replaces_a_folder_of_other_files(tmp_path: Path) -> None:
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    with pytest.raises(ModelFolderError, match=r"not a model's \(e.g. todo.txt\)"):
        save_predictor(tmp_path / "notes", {"on": build_ego_model(EgoConfig(), 1)})
    assert (tmp_path / "notes" / "todo.txt").read_text() == "mine"


def test_a_crash_between_the_two_renames_is_finished_by_the_next_load(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    """The state a kill leaves after the old folder was moved aside and before the new one
    was moved in (a process id that no longer runs): the next load moves the new one in."""
    folder = _save(tmp_path / "model", embeddings, 1)
    new = _save(tmp_path / "new", embeddings, 2)
    expected = _answer(new, ycb_root)
    dead = 2**22 + 1  # above Linux's largest process id: no such process
    os.rename(folder, tmp_path / f".model.old-{dead}-0a0a0a0a")
    os.rename(new, tmp_path / f".model.new-{dead}-0a0a0a0a")
    assert _answer(folder, ycb_root) == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]
    # Killed before the new folder was whole (no manifest): the old one comes back.
    old = _answer(folder, ycb_root)
    os.rename(folder, tmp_path / f".model.old-{dead}-0b0b0b0b")
    staging = _save(tmp_path / "half", embeddings, 3)
    (staging / MANIFEST_NAME).unlink()
    os.rename(staging, tmp_path / f".model.new-{dead}-0b0b0b0b")
    assert _answer(folder, ycb_root) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_a_full_disk_leaves_the_old_folder_as_it_was(
    tmp_path: Path, embeddings: ObjectEmbeddings, ycb_root: Path
) -> None:
    """A save whose writes fail part way (a file-size limit: each write past it fails as on a
    full disk) keeps the folder there before and leaves nothing beside it."""
    folder = _save(tmp_path / "model", embeddings, 1)
    before = _answer(folder, ycb_root)
    models = {"in": build_ego_model(EgoConfig(), 7), "on": build_ego_model(EgoConfig(), 8)}
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    for limit in (2_000, 30_000):  # the first part fails, or a later one
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
        try:
            with pytest.raises(ModelFolderError, match="cannot write the model folder"):
                save_predictor(folder, models, embeddings=embeddings, prior=_prior(embeddings, 9))
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        assert _answer(folder, ycb_root) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def _train_model(
    trials: Path, model: Path, seed: int, ycb_root: Path, cache: Path
) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "inon", "experiment", "train-model", "--trials", str(trials)]
    command += ["--model", str(model), "--row", "Ego", "--epochs", "1", "--seed", str(seed)]
    command += ["--root", str(ycb_root)]
    env = {**os.environ, "INON_CACHE": str(cache), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,
    )


def _kill_when(process: subprocess.Popen[bytes], folder: Path, files: int) -> bool:
    """SIGKILL `process` once the folder it writes beside `folder` holds `files` entries
    (`files` = -1: once its manifest is written); False when it ended first."""
    while process.poll() is None:
        for staging in folder.parent.glob(f".{folder.name}.new-*"):
            try:
                entries = {p.name for p in staging.iterdir()}
            except FileNotFoundError:
                continue
            if (MANIFEST_NAME in entries) if files < 0 else len(entries) >= files:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                return True
        time.sleep(0.0005)
    return False


def test_kill_9_of_train_model_leaves_the_old_model_or_the_new_one(
    small_trials: Path,
    ycb_root: Path,
    embeddings: ObjectEmbeddings,
    embeddings_cache_root: Path,
    tmp_path: Path,
) -> None:
    """train-model killed at several points while it writes its folder: `inon predict` then
    answers exactly as the old model or the new one, or refuses; never a mix; the rerun
    leaves the new model and nothing beside it."""
    model = _save(tmp_path / "model", embeddings, 1)
    old = _answer(model, ycb_root)
    answers: list[tuple[bool, tuple[Prediction, Prediction] | ModelError]] = []
    for files in (1, -1):
        process = _train_model(small_trials, model, 2, ycb_root, embeddings_cache_root)
        killed = _kill_when(process, model, files)
        try:
            answers.append((killed, _answer(model, ycb_root)))
        except ModelError as error:
            answers.append((killed, error))
    final = _train_model(small_trials, model, 2, ycb_root, embeddings_cache_root)
    assert final.wait() == 0
    new = _answer(model, ycb_root)
    assert new[0].p_in != old[0].p_in and new[1].p_in != old[1].p_in
    assert any(killed for killed, _ in answers)
    for _, answer in answers:
        assert answer in (old, new) or isinstance(answer, ModelError), answer
    assert leftovers(model) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["model"]
