"""The command-line options several commands share, declared once as `Annotated` aliases.

A command takes one by annotating its parameter and giving the default there, e.g.
`workers: Workers = 2` or `registry: Registry = None`; the flag, its aliases and its help
are the same in every command; a choice (--executor) is parsed into its Literal type. Importing
this module loads typer only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import EXECUTOR_HELP, RAY_ADDRESS_HELP
from inon.choices import ExecutorKind, executor_kind

# --root, as every command names it; --data-root, its older name in ingest and sim, works too.
DataRoot = Annotated[
    Path | None,
    typer.Option(
        "--root",
        "--data-root",
        help="The paper's data: a folder holding its data/ and src/ (default: the installed copy).",
    ),
]
Registry = Annotated[
    Path | None,
    typer.Option(
        "--registry",
        help="Object registry folder (default: $INON_OBJECTS, else ~/.local/share/inon/objects).",
    ),
]
ResultsOut = Annotated[Path, typer.Option("--out", help="Results directory.")]
Workers = Annotated[int, typer.Option("--workers", min=1, help="Parallel worker processes.")]
Executor = Annotated[
    ExecutorKind, typer.Option("--executor", parser=executor_kind, help=EXECUTOR_HELP)
]
RayAddress = Annotated[str | None, typer.Option("--ray-address", help=RAY_ADDRESS_HELP)]
