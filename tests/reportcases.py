"""A small real results folder for the report tests: the object-data experiments and the
egocentric one (Table II rows) at 2 seeds x 1 epoch, on a synthetic pooled trial dataset;
and the reader of the built HTML page (its attributes, ids, tables and inline images)."""

from __future__ import annotations

import base64
import io
import re
from html.parser import HTMLParser
from pathlib import Path

from PIL import Image

from inon.data import RobotPair, RobotPairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.results_writer import write_results
from inon.experiments.engine.spec import TABLE_II_ROWS
from inon.experiments.tables.egocentric import run_egocentric_experiment, write_egocentric_results
from inon.experiments.tables.objectdata_jobs import run_allpairs_table, run_robot_no_ego_table
from inon.trials import Trial, TrialDataset
from trialcases import Blob, Scene, outcome_pairs, outcome_trial

CONFIG = TrainConfig(seeds=(1, 2), epochs=1)
PAIRS_PER_FOLD = {"train": 4, "dev": 2, "test": 3}  # per outcome (IN yes, IN no, ON only)
TRIALS_PER_PAIR = 2


# A blob on top of the target (drawn in the pre scan) for ON, lower inside it for IN, beside
# it otherwise.
SCENE = Scene(
    background=(120, 140),
    depth=0.7,
    target=Blob((slice(18, 34), slice(22, 42)), -0.08, (60, 60, 160)),
    inside=Blob((slice(22, 30), slice(28, 36)), 0.03, (210, 60, 40)),
    on_top=Blob((slice(14, 26), slice(26, 38)), -0.05, (230, 200, 40)),
    beside=Blob((slice(6, 14), slice(48, 58)), -0.04, (40, 190, 70)),
)


def synthetic_trial(pair: RobotPair, trial: int, seed: int) -> Trial:
    """A pooled trial whose colour and depth change shows the outcome (`SCENE`)."""
    return outcome_trial(pair, trial, seed, SCENE)


def chosen_pairs(robot_pairs: RobotPairs) -> list[RobotPair]:
    return outcome_pairs(robot_pairs, PAIRS_PER_FOLD, on_only=PAIRS_PER_FOLD)


def make_trials(path: Path, robot_pairs: RobotPairs) -> Path:
    dataset = TrialDataset.create(path, resolution="pooled")
    dataset.add_many(
        synthetic_trial(pair, trial, seed=100 * index + trial)
        for index, pair in enumerate(chosen_pairs(robot_pairs))
        for trial in range(TRIALS_PER_PAIR)
    )
    return path


def make_results(out: Path, ctx: ExperimentContext, trials: Path) -> Path:
    """allpairs.json, robotpairs_no_ego.json and robotpairs_ego.json under `out`, as the
    experiment CLI writes them."""
    pretrained = out / "pretrained"
    meta = ctx.metadata() | {"train_config": CONFIG.as_dict()}
    allpairs = run_allpairs_table(ctx, CONFIG, pretrained)
    write_results(out, "allpairs", allpairs, meta, "Table A1")
    no_ego = run_robot_no_ego_table(ctx, CONFIG, pretrained)
    write_results(out, "robotpairs_no_ego", no_ego, meta, "Table A2 (no ego)")
    result = run_egocentric_experiment(
        trials, ctx=ctx, config=CONFIG, pretrained_dir=pretrained, rows=TABLE_II_ROWS
    )
    write_egocentric_results(out, result)
    return out


class PageParser(HTMLParser):
    """Collects the attributes that can point outside the page, the ids, and table rows."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []
        self.external: list[tuple[str, str, str]] = []
        self.ids: set[str] = set()
        self.rows_per_table: list[int] = []
        self._open_tables: list[int] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {name: value or "" for name, value in attrs}
        if "id" in values:
            self.ids.add(values["id"])
        if tag == "img":
            self.images.append(values.get("src", ""))
        if tag == "table":
            self._open_tables.append(0)
        if tag == "tr" and self._open_tables:
            self._open_tables[-1] += 1
        for name in ("src", "href", "srcset", "action", "poster", "data"):
            if name not in values:
                continue
            value = values[name]
            if name == "href":
                self.links.append(value)
                if not value.startswith("#"):
                    self.external.append((tag, name, value))
            elif not value.startswith("data:"):
                self.external.append((tag, name, value))

    def handle_endtag(self, tag: str) -> None:
        if tag == "table" and self._open_tables:
            self.rows_per_table.append(self._open_tables.pop())


def parse(page: str) -> PageParser:
    parser = PageParser()
    parser.feed(page)
    return parser


def decode_image(uri: str) -> Image.Image:
    match = re.fullmatch(r"data:image/(png|jpeg);base64,([A-Za-z0-9+/=]+)", uri)
    assert match, uri[:80]
    image = Image.open(io.BytesIO(base64.b64decode(match.group(2), validate=True)))
    image.load()
    return image
