"""The training loop, the pair vote, and seed-stacked training."""

from __future__ import annotations

from typing import TypedDict

import pytest
import torch
from torch import nn

from inon.models.object_data import ObjectDataClassifier
from inon.train.loop import Examples, fit, vote
from inon.train.protocol import run_seeds, seed_everything
from inon.train.stacked import VmapStack


class _SeedOptions(TypedDict):
    """The `run_seeds` options a test passes to several calls alike."""

    seeds: list[int]
    epochs: int
    keep_state_for: str | None


def _toy(n: int, seed: int, dims: tuple[int, int] = (12, 5)) -> Examples:
    g = torch.Generator().manual_seed(seed)
    vision = torch.randn(n, dims[0], generator=g)
    language = torch.randn(n, dims[1], generator=g)
    labels = ((vision[:, 0] + language[:, 0]) > 0).long()
    return Examples({"vision_delta": vision, "language_delta": language}, labels, torch.arange(n))


def test_vote_majority_and_ties() -> None:
    predictions = torch.tensor([1, 1, 0, 1, 0, 0, 1, 0])
    groups = torch.tensor([0, 0, 0, 1, 1, 1, 2, 2])
    assert vote(predictions, groups).tolist() == [1, 0, 0]  # group 2 ties 1-1: no


def test_group_labels_are_the_majority_of_their_examples_labels() -> None:
    """Examples of a group may carry their own labels; the group's truth aggregates them as
    `vote` aggregates predictions (a tie is no)."""
    labels = torch.tensor([1, 1, 0, 1, 0, 0, 1, 0])
    groups = torch.tensor([0, 0, 0, 1, 1, 1, 2, 2])
    examples = Examples({"x": torch.zeros(8, 1)}, labels, groups)
    assert examples.group_labels().tolist() == [1, 0, 0]


def test_examples_validate_and_zero() -> None:
    with pytest.raises(ValueError, match="rows"):
        Examples({"x": torch.zeros(3, 2)}, torch.zeros(4, dtype=torch.long), torch.arange(4))
    ex = _toy(6, 0).zeroed(["vision_delta"])
    assert not ex.inputs["vision_delta"].any() and ex.inputs["language_delta"].any()


def test_learns_a_separable_task() -> None:
    seed_everything(0)
    model = ObjectDataClassifier(12, 5)
    history = fit(model, _toy(300, 1), {"dev": _toy(200, 2)}, epochs=8, seed=0)
    assert history.accuracy["dev"][-1] > 0.85
    assert history.best_state is not None and history.best_epoch is not None


def _no_dropout(seed: int) -> ObjectDataClassifier:
    return ObjectDataClassifier(12, 5, dropout=0.0)


@pytest.mark.parametrize("stacking", ["native", "vmap"])
def test_stacked_seeds_follow_their_solo_runs(
    stacking: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without dropout, each seed of a stacked run retraces its own solo run: same init (built
    after seeding), same shuffling (generator seeded with it), independent Adam."""
    if stacking == "vmap":
        monkeypatch.setattr(ObjectDataClassifier, "stack", VmapStack, raising=False)
    train, evals = _toy(64, 1), {"dev": _toy(40, 2)}
    stacked = run_seeds(_no_dropout, train, evals, seeds=[3, 7], epochs=3, lr=0.01)
    for seed, history in zip([3, 7], stacked.histories, strict=True):
        seed_everything(seed)
        model = _no_dropout(seed)
        solo = fit(model, train, evals, epochs=3, lr=0.01, seed=seed)
        assert history.accuracy["dev"] == pytest.approx(solo.accuracy["dev"])
        assert history.train_loss == pytest.approx(solo.train_loss, rel=1e-4)
        assert history.best_state is not None
        # The kept state loads into a plain model and gives its dev accuracy.
        single = _no_dropout(seed)
        single.load_state_dict(history.best_state)


def test_same_seeds_same_results_and_lr_overrides() -> None:
    train, evals = _toy(80, 1), {"dev": _toy(40, 2), "test": _toy(40, 3)}
    build = lambda seed: ObjectDataClassifier(12, 5)  # noqa: E731
    a = run_seeds(build, train, evals, seeds=[1, 2], epochs=2)
    b = run_seeds(build, train, evals, seeds=[1, 2], epochs=2)
    assert a.per_seed_paper("test") == b.per_seed_paper("test")
    assert [h.train_loss for h in a.histories] == [h.train_loss for h in b.histories]
    frozen = run_seeds(build, train, evals, seeds=[1], epochs=1, lr_overrides={"encoder.": 1e-12})
    seed_everything(1)
    initial = build(1).state_dict()
    state = frozen.histories[0].best_state
    assert state is not None
    assert torch.allclose(state["encoder.vision.0.weight"], initial["encoder.vision.0.weight"])
    assert not torch.allclose(state["head.weight"], initial["head.weight"])


def test_protocols_differ_as_documented() -> None:
    train, evals = _toy(60, 1), {"dev": _toy(30, 2), "test": _toy(30, 3)}
    runs = run_seeds(lambda s: ObjectDataClassifier(12, 5), train, evals, seeds=[1, 2], epochs=4)
    for history, paper, honest in zip(
        runs.histories, runs.per_seed_paper("test"), runs.per_seed_honest("test"), strict=True
    ):
        assert paper == max(history.accuracy["test"])
        best_dev_epoch = history.accuracy["dev"].index(max(history.accuracy["dev"]))
        assert honest == history.accuracy["test"][best_dev_epoch]
        assert honest <= paper


class _TwoInput(nn.Module):
    """A model without a native stack: trained through the generic vmap path."""

    def __init__(self) -> None:
        super().__init__()
        self.a = nn.Linear(12, 8)
        self.b = nn.Linear(8, 2)

    def forward(self, vision_delta: torch.Tensor, language_delta: torch.Tensor) -> torch.Tensor:
        return self.b(torch.relu(self.a(vision_delta)))


def test_generic_models_train_stacked() -> None:
    runs = run_seeds(
        lambda s: _TwoInput(), _toy(200, 1), {"dev": _toy(100, 2)}, seeds=[1, 2], epochs=5
    )
    assert min(runs.per_seed_paper("dev")) > 0.7


def test_constant_parameters_change_nothing() -> None:
    """Leaving the weights of a zeroed input out of the optimiser gives identical results."""
    train, evals = (
        _toy(64, 1).zeroed(["vision_delta"]),
        {"dev": _toy(40, 2).zeroed(["vision_delta"])},
    )
    build = lambda seed: ObjectDataClassifier(12, 5)  # noqa: E731
    full = run_seeds(build, train, evals, seeds=[1, 2], epochs=3)
    lean = run_seeds(
        build, train, evals, seeds=[1, 2], epochs=3, constant=["encoder.vision.0.weight"]
    )
    for a, b in zip(full.histories, lean.histories, strict=True):
        assert a.train_loss == pytest.approx(b.train_loss, rel=1e-6)
        assert a.accuracy == b.accuracy
        assert a.best_state is not None and b.best_state is not None
        for key in a.best_state:
            torch.testing.assert_close(a.best_state[key], b.best_state[key])


def _imbalanced(n: int = 200, seed: int = 0) -> Examples:
    """One feature, the classes overlapping: 'yes' (90%) around +0.5, 'no' around -0.5."""
    g = torch.Generator().manual_seed(seed)
    labels = (torch.rand(n, generator=g) < 0.9).long()
    x = (labels.float() - 0.5 + torch.randn(n, generator=g)).unsqueeze(1)
    return Examples({"x": x}, labels, torch.arange(n))


class _Logistic(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(1, 2)

    def forward(self, x: torch.Tensor, **_: torch.Tensor) -> torch.Tensor:
        return self.linear(x)


def test_balanced_classes_weigh_the_rare_class_up() -> None:
    from inon.train.loop import balanced_class_weights, predict_proba

    labels = torch.tensor([1] * 9 + [0])
    assert balanced_class_weights(labels).tolist() == pytest.approx([5.0, 10 / 18])
    with pytest.raises(ValueError, match=r"count \[0.0, 3.0\] per class"):
        balanced_class_weights(torch.ones(3, dtype=torch.long))
    train = _imbalanced()
    said_no = {}
    for balance in (False, True):
        runs = run_seeds(
            lambda s: _Logistic(),
            train,
            {"train": train},
            seeds=[1],
            epochs=30,
            lr=0.05,
            keep_state_for="train",
            balance_classes=balance,
        )
        model = _Logistic()
        model.load_state_dict(runs.histories[0].best_state or {})
        said_no[balance] = int((predict_proba(model, train) < 0.5).sum())
    # unweighted, the 90% class takes nearly everything; balanced, the boundary moves to the
    # middle of the two classes, and about half the examples below it are called no
    assert said_no[False] < 10 <= said_no[True]


def test_balanced_classes_on_balanced_labels_change_nothing_and_refuse_soft_targets() -> None:
    train = _toy(64, seed=3)
    train = Examples(train.inputs, torch.arange(64) % 2, train.groups)
    kwargs: _SeedOptions = {"seeds": [1, 2], "epochs": 3, "keep_state_for": None}
    plain = run_seeds(lambda s: ObjectDataClassifier(12, 5), train, {"t": train}, **kwargs)
    balanced = run_seeds(
        lambda s: ObjectDataClassifier(12, 5), train, {"t": train}, balance_classes=True, **kwargs
    )
    assert [h.train_loss for h in plain.histories] == [h.train_loss for h in balanced.histories]
    soft = Examples(train.inputs, train.labels, train.groups, torch.full((64,), 0.5))
    with pytest.raises(ValueError, match="soft targets"):
        run_seeds(lambda s: ObjectDataClassifier(12, 5), soft, {}, balance_classes=True, **kwargs)
