"""The honest check that new objects work: the paper's test-fold objects, registered under new
names through the registry (their photos and expressions from the data), get the same answers
from a model trained without them as through the built-in path; and a model whose encoders
cannot embed new objects is refused clearly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.data import load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.training.object_prior import train_prior
from inon.features.objects import ObjectEmbeddings
from inon.models.ego import EgoConfig, build_ego_model
from inon.objects import ObjectRegistry, ObjectTable
from inon.predict import PredictError, Predictor, Scan, save_predictor
from inon.predict_cli import predict_command

NEW = "mine-"  # the prefix of the new names


@pytest.fixture(scope="module")
def trained_dir(
    tmp_path_factory: pytest.TempPathFactory, ycb_root: Path, embeddings: ObjectEmbeddings
) -> Path:
    """M_ego+obj (untrained) and the object-data prior trained on the train Robot Pairs only:
    no test-fold object is seen in training (dev chooses the epoch)."""
    robot = load_robot_pairs(ycb_root)
    prior, meta = train_prior(
        embeddings,
        robot,
        row_label="L+V",
        seed=1,
        config=TrainConfig(seeds=(1,), epochs=4),
        pretrained_dir=None,
        relations=("in", "on"),
    )
    config = EgoConfig(
        object_data=True,
        vision_dim=embeddings.vision.shape[1],
        language_dim=embeddings.language.shape[1],
    )
    folder = tmp_path_factory.mktemp("trained") / "model"
    save_predictor(
        folder,
        {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)},
        embeddings=embeddings,
        prior=prior,
        prior_metadata=meta.to_json(),
    )
    return folder


@pytest.fixture(scope="module")
def registry(tmp_path_factory: pytest.TempPathFactory, objects: ObjectTable) -> ObjectRegistry:
    """Every test-fold object registered again as NEW + name, from its photo and expressions."""
    folder = ObjectRegistry.open(tmp_path_factory.mktemp("registry") / "objects", create=True)
    for info in objects.in_fold("test"):
        folder.add(
            NEW + info.name,
            photos=list(info.image_paths),
            descriptions=[" ".join(tokens) for tokens in info.expressions],
            paper=objects,
            container=info.is_container,
        )
    return folder


def test_registered_copies_answer_as_the_built_in_objects(
    trained_dir: Path, registry: ObjectRegistry, ycb_root: Path
) -> None:
    predictor = Predictor.load(trained_dir, root=ycb_root, registry=registry)
    test_pairs = [(p.grasped, p.target) for p in load_robot_pairs(ycb_root).get("test", "on")]
    grasped, target = [g for g, _ in test_pairs], [t for _, t in test_pairs]
    built_in = predictor.predict_prior_many(grasped, target)
    through = predictor.predict_prior_many([NEW + g for g in grasped], [NEW + t for t in target])
    for a, b in zip(built_in, through, strict=True):
        assert b.grasped == NEW + a.grasped and b.target_is_container == a.target_is_container
        assert b.p_on == pytest.approx(a.p_on, abs=1e-5)
        assert b.p_in == pytest.approx(a.p_in, abs=1e-5)
    # the registered embeddings equal those saved with the model (same encoders, same inputs)
    embeddings = predictor.object_embeddings([NEW + n for n in grasped])
    saved = Predictor.load(trained_dir, root=ycb_root).embeddings
    assert saved is not None
    for name in set(grasped):
        row, new_row = saved.row(name), embeddings.row(NEW + name)
        np.testing.assert_allclose(embeddings.vision[new_row], saved.vision[row], atol=1e-5)
        np.testing.assert_allclose(embeddings.language[new_row], saved.language[row], atol=1e-6)
    # with scans too: the M_ego+obj model reads the registered objects' embeddings
    rng = np.random.default_rng(0)
    scan = Scan(
        rng.integers(0, 256, (48, 64, 3), dtype=np.uint8), np.full((48, 64), 0.6, np.float32)
    )
    a = predictor.predict(scan, scan, grasped=grasped[0], target=target[0])
    b = predictor.predict(scan, scan, grasped=NEW + grasped[0], target=NEW + target[0])
    assert b.p_on == pytest.approx(a.p_on, abs=1e-5) and b.scan_used


def test_the_cli_answers_for_registered_objects_without_scans(
    trained_dir: Path, registry: ObjectRegistry, ycb_root: Path
) -> None:
    import json

    import typer

    cli = typer.Typer()
    cli.command()(predict_command)
    pair = load_robot_pairs(ycb_root).get("test", "in")[0]
    answers = []
    for grasped, target in ((pair.grasped, pair.target), (NEW + pair.grasped, NEW + pair.target)):
        result = CliRunner().invoke(
            cli,
            ["--model", str(trained_dir), "--grasped", grasped, "--target", target]
            + ["--root", str(ycb_root), "--registry", str(registry.path)],
        )
        assert result.exit_code == 0, result.output
        answers.append(json.loads(result.stdout))
    assert answers[1]["scan_used"] is False and answers[1]["target"] == NEW + pair.target
    assert answers[1]["p_in"] == pytest.approx(answers[0]["p_in"], abs=1e-5)


def test_a_model_whose_encoders_cannot_embed_new_objects_is_refused(
    tmp_path: Path, registry: ObjectRegistry, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    other = ObjectEmbeddings(
        embeddings.names,
        embeddings.vision,
        embeddings.language,
        "resnet152:0123456789ab/full",
        embeddings.language_encoder,
    )
    config = EgoConfig(
        object_data=True,
        vision_dim=embeddings.vision.shape[1],
        language_dim=embeddings.language.shape[1],
    )
    save_predictor(tmp_path / "resnet", {"on": build_ego_model(config, 1)}, embeddings=other)
    predictor = Predictor.load(tmp_path / "resnet", root=ycb_root, registry=registry)
    scan = Scan(np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 0.6, np.float32))
    name = registry.names[0]
    with pytest.raises(PredictError, match="give its ResNet-152 weights file"):
        predictor.predict(scan, scan, grasped=name, target="065-a_cups")
    # the paper's objects still answer from the saved embeddings
    assert predictor.predict(scan, scan, grasped="063-f_marbles", target="065-a_cups").p_on


def test_a_prior_whose_dev_pairs_are_one_class_is_not_calibrated(
    ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    from dataclasses import replace as replaced

    robot = load_robot_pairs(ycb_root)
    pairs = [p for p in robot.pairs if p.fold != "dev" or p.label_on == 1]
    _, meta = train_prior(
        embeddings,
        replaced(robot, pairs=pairs),
        row_label="L+V",
        seed=1,
        config=TrainConfig(seeds=(1,), epochs=1),
        pretrained_dir=None,
        relations=("on",),
    )
    assert meta.temperature == {"on": 1.0}
    assert "one class" in (meta.relations["on"].calibration.note or "")
