"""`inon objects add | add-photos | list | show | remove`: the user's object registry."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, cast

import typer

from inon._cli_util import err_console, reports_errors
from inon.cli_options import DataRoot, Registry
from inon.data import load_objects
from inon.objects.errors import RegistryError
from inon.objects.geometry import MATERIALS, SHAPES, Geometry, Shape
from inon.objects.registry import ObjectRegistry
from inon.objects.table import ObjectInfo, ObjectTable

# The encoders `inon objects add` embeds with (those `inon experiment` uses by default).
# The encoders are imported inside, so `--help` loads no torch (tests/test_cli.py).
DEFAULT_ENCODERS = {"vision": "efficientnet-lite0/full", "language": "glove-6b-50d"}

app = typer.Typer(
    help="Register your own objects (photos, descriptions, geometry) so inon answers for them.",
    no_args_is_help=True,
)


def _numbers(text: str, option: str, count: int) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        raise RegistryError(f"{option} {text!r}: expected {count} numbers") from None
    if len(values) != count:
        raise RegistryError(f"{option} {text!r}: expected {count} numbers, got {len(values)}")
    return values


def geometry_from_options(
    shape: str | None,
    size: str | None,
    mass: float | None,
    opening: float | None,
    material: str,
    color: str | None,
) -> Geometry | None:
    """The geometry the options describe, or None when none is given (then sizes are not
    allowed alone: a shape needs its size and mass)."""
    given = {"--size": size, "--mass": mass, "--opening": opening, "--color": color}
    if shape is None:
        stray = [k for k, v in given.items() if v is not None]
        if stray:
            raise RegistryError(f"{', '.join(stray)} describe a shape: give --shape too")
        return None
    if size is None or mass is None:
        raise RegistryError(f"--shape {shape} needs --size X,Y,Z (metres) and --mass (kg)")
    x, y, z = _numbers(size, "--size", 3)
    rgb = (0.6, 0.6, 0.6) if color is None else _numbers(color, "--color", 3)
    return Geometry(
        shape=cast(Shape, shape),  # validated by Geometry
        size=(x, y, z),
        mass=mass,
        opening=opening,
        material=material,
        color=(rgb[0], rgb[1], rgb[2]),
    )


def _paper(root: Path | None) -> ObjectTable:

    return load_objects(root)


def _embedder(registry: ObjectRegistry, missing: list[str]) -> Callable[[ObjectInfo], None]:
    """Embeds a would-be entry with the default encoders (cached in the registry), noting in
    `missing` the description words the language encoder has no vector for."""
    from inon.features.objects import embed_registered, encoders_from_names

    def check(info: ObjectInfo) -> None:
        vision, language = encoders_from_names(DEFAULT_ENCODERS)
        embeddings = embed_registered([info], registry, vision, language)
        missing.extend(embeddings.out_of_vocabulary.get(info.name, []))

    return check


@app.command("add")
@reports_errors
def add_command(
    name: Annotated[str, typer.Argument(help="A new name (not one of the paper's 90).")],
    photo: Annotated[
        list[Path] | None,
        typer.Option("--photo", help="A photo of the object (give several views)."),
    ] = None,
    describe: Annotated[
        list[str] | None,
        typer.Option("--describe", help='A short description, e.g. "small blue mug" (1 or more).'),
    ] = None,
    container: Annotated[
        bool, typer.Option("--container", help="The object can hold others (cup, bowl, bin).")
    ] = False,
    shape: Annotated[
        str | None, typer.Option("--shape", help=f"For the simulator: {', '.join(SHAPES)}.")
    ] = None,
    size: Annotated[
        str | None,
        typer.Option(
            "--size",
            help="X,Y,Z in metres: a box's sides; a cylinder's or sphere's diameter, diameter, "
            "height; a container's outer diameter at the rim, at the bottom, height.",
        ),
    ] = None,
    mass: Annotated[float | None, typer.Option("--mass", help="Mass in kg.")] = None,
    opening: Annotated[
        float | None, typer.Option("--opening", help="A container's inner rim diameter (m).")
    ] = None,
    material: Annotated[
        str, typer.Option("--material", help=f"Surface: {', '.join(MATERIALS)}.")
    ] = "plastic",
    color: Annotated[
        str | None, typer.Option("--color", help="R,G,B in [0, 1] for the simulator.")
    ] = None,
    embed: Annotated[
        bool,
        typer.Option(
            "--embed/--no-embed",
            help="Compute and cache its embeddings with the default encoders now.",
        ),
    ] = True,
    registry: Registry = None,
    root: DataRoot = None,
) -> None:
    """Register an object: its photos are copied, its descriptions kept, everything validated
    first; the entry appears whole or not at all. Prints the entry as JSON."""
    geometry = geometry_from_options(shape, size, mass, opening, material, color)
    folder = ObjectRegistry.open(registry, create=True)
    missing: list[str] = []
    entry = folder.add(
        name,
        photos=photo or [],
        descriptions=describe or [],
        paper=_paper(root),
        container=container,
        geometry=geometry,
        check=_embedder(folder, missing) if embed else None,
    )
    if missing:
        err_console.print(f"note: no word vector for {', '.join(sorted(set(missing)))}")
    print(json.dumps(entry.summary(), indent=2))


@app.command("add-photos")
@reports_errors
def add_photos_command(
    name: Annotated[str, typer.Argument(help="A registered object, or one of the paper's.")],
    photo: Annotated[
        list[Path] | None, typer.Option("--photo", help="Another photo of it.")
    ] = None,
    registry: Registry = None,
    root: DataRoot = None,
) -> None:
    """More photos of an object: its vision embedding becomes the mean over all its photos
    (for a paper object: its photo and these)."""
    folder = ObjectRegistry.open(registry, create=True)
    entry = folder.add_photos(name, photo or [], paper=_paper(root))
    print(json.dumps(entry.summary(), indent=2))


@app.command("list")
@reports_errors
def list_command(registry: Registry = None) -> None:
    """The registered objects, one line each (name, container, photos, geometry)."""
    folder = ObjectRegistry.open(registry)
    entries = list(folder)
    if not entries:
        err_console.print(f"no objects registered in {folder.path}")
    for entry in entries:
        kind = (
            "extra photos of a paper object"
            if entry.extends_paper_object
            else ("container" if entry.is_container else "object")
        )
        shape = "" if entry.geometry is None else f", {entry.geometry.shape}"
        print(f"{entry.name}\t{kind}, {len(entry.photos)} photo(s){shape}")


@app.command("show")
@reports_errors
def show_command(name: str, registry: Registry = None) -> None:
    """One entry as JSON."""
    print(json.dumps(ObjectRegistry.open(registry).get(name).summary(), indent=2))


@app.command("remove")
@reports_errors
def remove_command(name: str, registry: Registry = None) -> None:
    """Remove an entry (its photos and entry go; cached embeddings are content-keyed)."""
    entry = ObjectRegistry.open(registry).remove(name)
    err_console.print(f"removed {entry.name}")
