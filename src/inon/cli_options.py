"""The command-line options several commands share, declared once as `Annotated` aliases.

A command takes one by annotating its parameter and giving the default there, e.g.
`workers: Workers = 2` or `registry: Registry = None`; the flag, its aliases and its help
are the same in every command; a choice (--executor) is parsed into its Literal type. Importing
this module loads typer only.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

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
ModelOption = Annotated[
    Path | None,
    typer.Option(
        "--model",
        help="Saved model folder (inon experiment train-model; default: the detector shipped "
        "with inon).",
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

R = TypeVar("R")


def option_group(name: str, group: type[Any]) -> Callable[[Callable[..., R]], Callable[..., R]]:
    """A command's options declared once for several commands, as a dataclass.

    The command's parameter `name` (annotated `group`, with any default) stands for the
    group's fields: each field, annotated with its option (e.g. `seeds: Seeds = 10`), takes
    the parameter's place among the command's options, in the order declared, and the command
    is called with `name=group(**those values)`. So `--help` lists the same options, in the
    same places, as if each were written out in every command.
    """
    fields = dataclasses.fields(group)
    hints = typing.get_type_hints(group, include_extras=True)
    for field in fields:
        if field.default is dataclasses.MISSING:
            raise TypeError(f"{group.__name__}.{field.name} needs a default to be an option")
    expanded = [
        inspect.Parameter(
            field.name,
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
            default=field.default,
            annotation=hints[field.name],
        )
        for field in fields
    ]

    def decorate(command: Callable[..., R]) -> Callable[..., R]:
        signature = inspect.signature(command, eval_str=True)
        if name not in signature.parameters:
            raise TypeError(f"{command.__name__} has no parameter {name!r}")
        parameters: list[inspect.Parameter] = []
        for parameter in signature.parameters.values():
            parameters += expanded if parameter.name == name else [parameter]

        @functools.wraps(command)
        def wrapper(**values: Any) -> R:
            grouped = {field.name: values.pop(field.name) for field in fields}
            return command(**values, **{name: group(**grouped)})

        new = signature.replace(parameters=parameters)
        wrapper.__dict__["__signature__"] = new  # what inspect.signature, and typer, read
        wrapper.__annotations__ = {p.name: p.annotation for p in parameters} | {
            "return": new.return_annotation
        }
        return wrapper

    return decorate
