"""A running service follows its model folder (`inon.serve.reload`): when the folder given as
--model is replaced by rename (as `inon.modelfolder` saves), the new model answers from then on
without a restart; a replacement that cannot be loaded leaves the old model answering."""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
from bench_serve import fresh_model  # noqa: E402
from inon.client import InonClient  # noqa: E402
from inon.predict import Predictor  # noqa: E402
from inon.serve.app import create_app  # noqa: E402
from inon.serve.reload import ModelReload  # noqa: E402
from servecases import GRASPED, TARGET, random_scans, running  # noqa: E402


def swap_in(new: Path, folder: Path) -> None:
    """Replace `folder` by `new` as a save does: the old one aside, the new one renamed in."""
    aside = folder.with_name(f".{folder.name}.old")
    os.rename(folder, aside)
    os.rename(new, folder)
    shutil.rmtree(aside)


def answer_of(client: InonClient) -> dict[str, object]:
    pre, post = random_scans(11)
    return client.predict(pre, post, grasped=GRASPED, target=TARGET)


def until_model(client: InonClient, reload: ModelReload, name: str) -> dict[str, object]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        answer = answer_of(client)
        if answer["model"] == name:
            return answer
        reload.wait(5)
    raise AssertionError(f"the service never answered with {name}")


def test_a_replaced_model_folder_answers_without_a_restart(
    served_model: Path, ycb_root: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "model"
    shutil.copytree(served_model, folder)
    other = fresh_model(tmp_path / "other", ycb_root)  # other weights: other answers

    def load() -> Predictor:
        return Predictor.load(folder, root=ycb_root)

    first = load()
    second = Predictor.load(other, root=ycb_root)
    assert first.model_name != second.model_name
    reload = ModelReload(folder, load)
    pre, post = random_scans(11)
    expected = second.answer(second.predict(pre, post, grasped=GRASPED, target=TARGET))
    app = create_app(first, model_dir=folder, reload=reload)
    with running(app) as url, InonClient(url) as client:
        assert answer_of(client)["model"] == first.model_name
        staged = tmp_path / ".model.new"
        shutil.copytree(other, staged)
        swap_in(staged, folder)
        assert until_model(client, reload, second.model_name) == expected
        assert client.model_card()["model"] == second.model_name
        assert reload.reloads == 1

        # A folder that cannot be loaded (a part missing): the model before goes on.
        broken = tmp_path / ".model.broken"
        shutil.copytree(served_model, broken)
        next(broken.glob("*.safetensors")).unlink()
        swap_in(broken, folder)
        answer_of(client)  # sees the change, starts the load
        reload.wait(60)
        assert answer_of(client) == expected
        assert (reload.reloads, reload.failures) == (1, 1)
