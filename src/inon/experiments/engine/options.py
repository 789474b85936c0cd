"""The options and helpers the `inon experiment` commands share: the encoder and training
option groups, the experiment context behind a progress bar, running a stage, printing a table.

Nothing heavy is imported at module level, so that `inon experiment ... --help` stays quick
(`tests/test_cli.py`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, cast

import typer

from inon._cli_util import (
    err_console,
    executor_config,
    progress_bar,
)
from inon._io import write_bytes, write_json, write_text
from inon.choices import (
    CROPS,
    DEFAULT_CROP,
    RELATIONS,
    Crop,
    LabelSource,
    Relation,
    label_source,
    parser,
    photo_crop,
)
from inon.cli_options import (
    Executor,
    RayAddress,
    ResultsOut,
    Workers,
)
from inon.data.readings import ON_READINGS, OnReading
from inon.experiments.engine.errors import ExperimentError
from inon.objects import ObjectRegistry

if TYPE_CHECKING:
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.engine.context import ExperimentContext
    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.experiments.engine.stages import Stage
    from inon.parallel import ExecutorConfig
    from inon.train.augment import Augmentation


Seeds = Annotated[int, typer.Option("--seeds", min=1, help="Seeds 1..N (the paper: 10).")]
Epochs = Annotated[int, typer.Option("--epochs", min=1, help="Epochs per run (the paper: 30).")]
Relations = Annotated[
    list[str] | None,
    typer.Option("--relation", help="'in' and/or 'on' (repeatable; default both)."),
]
SeedsPerRun = Annotated[
    int | None,
    typer.Option(
        "--seeds-per-run",
        min=1,
        help="Train the seeds in runs of this many, each kept when it ends (default: all in "
        "one run, the fastest; a seed's result depends on the run it is trained in).",
    ),
]
Vision = Annotated[
    str, typer.Option("--vision", help="Vision encoder: efficientnet-lite0 or resnet152.")
]
VisionWeights = Annotated[
    Path | None, typer.Option("--vision-weights", help="ResNet-152 torchvision weights file.")
]
PhotoCrop = Annotated[
    Crop, typer.Option("--crop", parser=photo_crop, help=f"Photo crop: {', '.join(CROPS)}.")
]
Language = Annotated[
    str, typer.Option("--language", help="Language encoder: glove-6b-50d, glove-file, minilm.")
]
GloveFile = Annotated[Path | None, typer.Option("--glove-file", help="GloVe text file.")]
Folds = Annotated[
    Path | None,
    typer.Option(
        "--folds",
        help="With --trials: your folds file (`inon trials split`) in place of the paper's "
        "Robot Pairs; each pair labelled from its trials.",
    ),
]
PriorDrops = Annotated[
    int,
    typer.Option(
        "--prior-drops",
        min=0,
        help="Physics prior P: simulated drops per All Pairs pair (3 per Robot Pair; physics "
        "only, cached); 0 leaves the "
        "prior rows out.",
    ),
]
Augment = Annotated[
    str,
    typer.Option(
        "--augment",
        help="Train the egocentric models on augmented scans: 'none' or comma-separated "
        "'flip', 'shift=N' (cells), 'jitter=SIGMA' (colour gain), 'scale=F' (zoom in "
        "[1/(1+F), 1+F]), 'holes=P' (up to P of the depth lost) (`inon.train.augment`).",
    ),
]
Labels = Annotated[
    LabelSource,
    typer.Option(
        "--labels",
        parser=label_source,
        help="'robot' (the robot's pair labels) or 'trials' (each trial its own label, e.g. the "
        "simulator's physics; a pair its trials' majority).",
    ),
]
OnReadingOne = Annotated[
    OnReading,
    typer.Option(
        "--on-reading",
        parser=parser(ON_READINGS),
        help="How the robot's ON labels are read: 'labelled' (the files as they are, the "
        "paper's tables) or 'paper' (ON := ON or IN, the paper's definition of ON).",
    ),
]


@dataclass(frozen=True)
class Encoders:
    """The object encoders a command embeds the objects with (default: the paper's); as an
    option group (`option_group`), --vision, --vision-weights, --crop, --language and
    --glove-file."""

    vision: Vision = "efficientnet-lite0"
    vision_weights: VisionWeights = None
    crop: PhotoCrop = DEFAULT_CROP
    language: Language = "glove-6b-50d"
    glove_file: GloveFile = None


@dataclass(frozen=True)
class Training:
    """Where a table's results go and how its rows train, on which executor: as an option
    group (`option_group`), --out, --seeds, --epochs, --workers, --executor, --ray-address."""

    out: ResultsOut = Path("results")
    seeds: Seeds = 10
    epochs: Epochs = 30
    workers: Workers = 2
    executor: Executor = "local"
    ray_address: RayAddress = None

    def config(self) -> TrainConfig:
        """Seeds 1..N, the epochs, the paper's other settings."""
        from inon.experiments.engine.config import TrainConfig

        return TrainConfig.first_seeds(self.seeds, self.epochs)

    def where(self) -> ExecutorConfig:
        return executor_config(self.executor, self.workers, self.ray_address)


def experiment_context(
    root: Path | None,
    encoders: Encoders = Encoders(),
    prior_drops: int = 0,
    workers: int | ExecutorConfig = 1,
    registry: Path | None = None,
    trials: Path | None = None,
    folds: Path | None = None,
) -> ExperimentContext:
    """The data and embeddings (registered objects included); with `folds`, the user's folds
    in place of the paper's Robot Pairs; with `prior_drops`, the physics prior of the pairs in
    use (the folds' pairs, registered objects with geometry included)."""
    from inon.experiments.engine.context import prepare, with_folds

    objects = ObjectRegistry.open(registry)
    if folds is not None and trials is None:
        raise ExperimentError("--folds needs --trials: the folds' pairs take their trials' labels")
    with progress_bar() as progress:
        task = progress.add_task("encoding objects", total=90 + len(objects))
        ctx = prepare(
            root,
            vision=encoders.vision,
            vision_weights=encoders.vision_weights,
            crop=encoders.crop,
            language=encoders.language,
            glove_file=encoders.glove_file,
            on_object=lambda _: progress.advance(task),
            registry=objects,
            on_left_out=lambda line: progress.console.print(
                f"note: {line}", highlight=False, markup=False
            ),
        )
    if folds is not None and trials is not None:
        ctx = with_folds(ctx, trials, folds)
    if prior_drops == 0:
        return ctx
    from inon.experiments.engine.physics_prior import PriorConfig

    return with_prior(ctx, PriorConfig(drops=prior_drops), workers)


def with_prior(
    ctx: ExperimentContext, config: PriorConfig, workers: int | ExecutorConfig
) -> ExperimentContext:
    """The context with the physics prior of its pairs (simulated once, cached), counted on a
    progress bar."""
    from inon.experiments.engine.context import ensure_prior

    with progress_bar() as progress:
        task = progress.add_task("physics prior (cached)", total=None)
        return ensure_prior(
            ctx,
            config,
            workers,
            progress=lambda n: progress.advance(task, n),
            on_total=lambda n: progress.update(task, total=n),
        )


def parse_sizes(text: str) -> list[int]:
    """--sizes: comma-separated integers, or a usage error."""
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        err_console.print(f"error: --sizes must be comma-separated integers, not {text!r}")
        raise typer.Exit(code=2) from None


def write_table(out: Path, name: str, result: object, markdown: str) -> None:
    """OUT/NAME.json and its markdown twin OUT/NAME.md; the markdown printed."""
    write_json(out / f"{name}.json", result)
    write_text(out / f"{name}.md", markdown)
    print(markdown)
    err_console.print(f"wrote {out / f'{name}.json'} and {out / f'{name}.md'}")


def write_study(
    out: Path,
    name: str,
    document: object,
    command: str,
    markdown: str,
    chart: bytes,
    notes: Iterable[str] = (),
) -> None:
    """OUT/NAME.json, OUT/NAME.md (the command above the markdown) and the chart OUT/NAME.png;
    the markdown printed, then each note and where the files went."""
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{name}.json", document)
    write_text(out / f"{name}.md", f"`{command}`\n\n{markdown}")
    write_bytes(out / f"{name}.png", chart)
    print(markdown)
    for line in notes:
        err_console.print(line, highlight=False, markup=False)
    err_console.print(f"wrote {out / name}.json, .md and .png")


Advance = Callable[[str], None]


def run_stage(
    make: Callable[[Advance], Stage], label: str, total: int | None, *, resume: bool = False
) -> Stage:
    """Run the stage `make` builds around a progress bar's advance (with `resume`, not when
    its output is there for the same settings); the stages say what they do on stderr."""
    from inon.experiments.engine.stages import run_stages

    with progress_bar() as progress:
        task = progress.add_task(label, total=total)
        stage = make(lambda _: progress.advance(task))
        run_stages([stage], err_console.print, resume=resume)
    return stage


def show_table(stage: Stage) -> None:
    """Print the table a stage wrote (its output's markdown twin) and say where it went."""
    assert stage.output is not None
    md_path = stage.output.with_suffix(".md")
    print(md_path.read_text())
    err_console.print(f"wrote {stage.output} and {md_path}")


JointWith = Annotated[
    Path | None,
    typer.Option(
        "--joint-with",
        help="A second trial set (e.g. simulated pairs of the train fold's objects, docs/"
        "research/sim2sim-pretraining/allpairs-train-no-robot-pairs.csv) whose train trials, "
        "labelled by their own outcomes, the egocentric models train on beside the Robot "
        "Pairs' own; refused if any of its train pairs names a dev or test object. Dev and "
        "test stay the Robot Pairs'.",
    ),
]


def parse_relations(given: list[str] | None) -> tuple[Relation, ...]:
    """--relation's values (default both), or a usage error."""
    relations = tuple(dict.fromkeys(given or RELATIONS))
    if any(r not in RELATIONS for r in relations):
        err_console.print(f"error: --relation must be 'in' or 'on', not {given!r}")
        raise typer.Exit(code=2)
    return cast("tuple[Relation, ...]", relations)


def augmentation_option(text: str) -> Augmentation | None:
    """--augment's value as an augmentation (None when it changes nothing), or a usage
    error."""
    from inon.train.augment import Augmentation

    try:
        augmentation = Augmentation.parse(text)
    except ValueError as error:
        err_console.print(f"error: --augment: {error}")
        raise typer.Exit(code=2) from None
    return augmentation if augmentation.active else None
