"""`inon experiment ...`: the group; each job's package registers its own commands.

`inon.experiments.tables.cli` (allpairs, robotpairs, robotpairs-no-ego),
`inon.experiments.training.cli` (train-model) and `inon.experiments.studies.cli`
(learning-curve, visibility, ego-diagnosis, ablation, robustness, adaptation). None imports
its stages at module level, so that `inon experiment ... --help` stays quick.
"""

from __future__ import annotations

import typer

from inon.experiments.studies import cli as studies_cli
from inon.experiments.tables import cli as tables_cli
from inon.experiments.training import cli as training_cli

app = typer.Typer(help="Run the paper's experiments (Tables I, A1, A2).", no_args_is_help=True)
tables_cli.register(app)
training_cli.register(app)
studies_cli.register(app)
