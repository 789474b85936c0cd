"""Batched answers of `inon serve` (`Predictor.predict_many`) are the one-at-a-time answers,
bit for bit: for the trained M_ego+obj of the service tests and a fresh M_att (the row
`inon predict` serves by default), at every batch size up to the service's largest, at 64x48
and 640x480, whatever CPU kernels torch picks; and concurrent requests of one turn of the event
loop are answered in one model call."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from inon.models.ego import EgoConfig, build_ego_model
from inon.models.rowwise import rowwise_twin
from inon.objects import ObjectTable
from inon.predict import Prediction, Predictor, Scan, save_predictor
from inon.serve.batching import DEFAULT_MAX_BATCH, Batcher
from trialcases import random_scans


@pytest.fixture(scope="module")
def attention_predictor(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Predictor:
    config = EgoConfig(detector="attention")
    models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
    folder = save_predictor(tmp_path_factory.mktemp("attention") / "model", models)
    return Predictor.load(folder, root=ycb_root)


def _cases(
    count: int, size: tuple[int, int], names: list[str], seed: int
) -> tuple[list[Scan], list[Scan], list[str], list[str]]:
    rng = np.random.default_rng(seed)
    pre, post, grasped, target = [], [], [], []
    for i in range(count):
        pre_rgb, post_rgb, pre_depth, post_depth = random_scans(size[1], size[0], seed + i)
        pre_depth[rng.random(pre_depth.shape) < 0.05] = np.nan  # a sensor's missing returns
        pre.append(Scan(pre_rgb, pre_depth))
        post.append(Scan(post_rgb, post_depth))
        grasped.append(names[int(rng.integers(len(names)))])
        target.append(names[int(rng.integers(len(names)))])
    return pre, post, grasped, target


@pytest.mark.parametrize("detector", ["paper", "attention"])
def test_batches_answer_as_one_at_a_time(
    detector: str,
    predictor: Predictor,
    attention_predictor: Predictor,
    objects: ObjectTable,
) -> None:
    chosen = predictor if detector == "paper" else attention_predictor
    names = [o.name for o in objects]
    for size, batches in (((64, 48), (2, 3, 8, DEFAULT_MAX_BATCH)), ((640, 480), (5, 16))):
        for count in batches:
            pre, post, grasped, target = _cases(count, size, names, seed=100 * count)
            batched = chosen.predict_many(pre, post, grasped, target)
            for i, answer in enumerate(batched):
                alone = chosen.predict(pre[i], post[i], grasped=grasped[i], target=target[i])
                assert (answer.p_in, answer.p_on) == (alone.p_in, alone.p_on), (size, count, i)


def test_twins_share_the_weights(predictor: Predictor) -> None:
    model = predictor.saved.models["on"]
    twin = rowwise_twin(model)
    assert {id(p) for p in twin.parameters()} == {id(p) for p in model.parameters()}


def test_concurrent_requests_are_one_batch(predictor: Predictor, objects: ObjectTable) -> None:
    names = [o.name for o in objects]
    pre, post, grasped, target = _cases(12, (64, 48), names, seed=7)

    async def ask_together() -> tuple[list[Prediction | BaseException], Batcher]:
        batcher = Batcher(predictor, max_batch=8)
        answers = await asyncio.gather(
            *(
                batcher.predict(a, b, grasped=g, target=t)
                for a, b, g, t in zip(pre, post, grasped, target, strict=True)
            ),
            batcher.predict(pre[0], post[0], grasped="no such thing at all", target=target[0]),
            return_exceptions=True,
        )
        return answers, batcher

    answers, batcher = asyncio.run(ask_together())
    assert (batcher.batches, batcher.trials) == (2, 12)  # 8 + 4: at most max_batch per call
    assert isinstance(answers[-1], Exception)  # an unknown name fails that request alone
    for i, answer in enumerate(answers[:-1]):
        alone = predictor.predict(pre[i], post[i], grasped=grasped[i], target=target[i])
        assert answer == alone
