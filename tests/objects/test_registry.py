"""The object registry: adding, listing, showing, removing; validation; never half-written."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from inon.cli import app
from inon.data import known_objects
from inon.objects import ObjectRegistry, ObjectTable, RegistryError, default_registry_dir, tokenize
from inon.objects.names import resolve_typed_name
from inon.objects.registry import REGISTRY_FILE
from registrycases import register_bin_block_and_shapeless
from scancases import png_header


def _photo(path: Path, seed: int = 0, size: tuple[int, int] = (64, 48)) -> Path:
    rng = np.random.default_rng(seed)
    Image.fromarray(rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)).save(path)
    return path


def _refused(
    registry: ObjectRegistry,
    names: tuple[str, ...],
    match: str,
    photo: Path,
    paper: ObjectTable,
    description: str = "cup",
) -> None:
    """Each of `names` is refused (a RegistryError matching `match`)."""
    for name in names:
        with pytest.raises(RegistryError, match=match):
            registry.add(name, photos=[photo], descriptions=[description], paper=paper)


def test_add_list_show_remove_through_the_cli(tmp_path: Path, ycb_root: Path) -> None:
    registry = tmp_path / "registry"
    photos = [_photo(tmp_path / "a.png", 1), _photo(tmp_path / "b.jpg", 2)]
    common = ["--registry", str(registry), "--root", str(ycb_root)]
    result = CliRunner().invoke(
        app,
        ["objects", "add", "blue_mug", "--photo", str(photos[0]), "--photo", str(photos[1])]
        + ["--describe", "Small, blue mug!", "--describe", "coffee cup", "--container"]
        + ["--shape", "container", "--size", "0.09,0.07,0.1", "--mass", "0.3"]
        + ["--opening", "0.08", "--no-embed", *common],
    )
    assert result.exit_code == 0, result.output
    shown = json.loads(result.stdout)
    assert shown["name"] == "blue_mug" and shown["container"] is True
    assert shown["descriptions"] == ["Small, blue mug!", "coffee cup"]
    entry = ObjectRegistry.open(registry).get("blue_mug")
    assert entry.expressions == (("small", "blue", "mug"), ("coffee", "cup"))
    for copy, original in zip(entry.photos, photos, strict=True):
        assert copy.read_bytes() == original.read_bytes()
        assert copy.is_relative_to(registry)
    assert entry.photo_sha256[0] == hashlib.sha256(photos[0].read_bytes()).hexdigest()
    assert entry.geometry is not None and entry.geometry.opening == 0.08

    listed = CliRunner().invoke(app, ["objects", "list", "--registry", str(registry)])
    assert listed.exit_code == 0 and listed.stdout.startswith("blue_mug\tcontainer, 2 photo(s)")
    one = CliRunner().invoke(app, ["objects", "show", "blue_mug", "--registry", str(registry)])
    assert json.loads(one.stdout)["photos"] == [str(p) for p in entry.photos]
    gone = CliRunner().invoke(app, ["objects", "remove", "blue_mug", "--registry", str(registry)])
    assert gone.exit_code == 0, gone.output
    assert len(ObjectRegistry.open(registry)) == 0
    assert sorted(p.name for p in (registry / "objects").iterdir()) == []


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--photo", "{text}", "--describe", "a mug"], "not an image that decodes"),
        (["--photo", "{missing}", "--describe", "a mug"], "photo not found"),
        (["--photo", "{tiny}", "--describe", "a mug"], "at least 16 a side"),
        (["--photo", "{huge}", "--describe", "a mug"], "photo is 400,000,000 pixels, more than"),
        (["--photo", "{large}", "--describe", "a mug"], "photo is 100,000,000 pixels, more than"),
        (["--photo", "{over}", "--describe", "a mug"], "photo is 9000x9000, more than inon"),
        (["--photo", "{photo}"], "at least one non-empty --describe"),
        (["--photo", "{photo}", "--describe", "  "], "at least one non-empty --describe"),
        (["--photo", "{photo}", "--describe", "!!"], "has no words"),
        (["--describe", "a mug"], "at least one --photo"),
        (["--photo", "{photo}", "--describe", "a mug", "--size", "1,1,1"], "give --shape too"),
        (
            ["--photo", "{photo}", "--describe", "a", "--shape", "box", "--size", "10,5,5"]
            + ["--mass", "1"],
            "implausible",
        ),
        (
            ["--photo", "{photo}", "--describe", "a", "--shape", "box", "--size", "0.1,0.1,0.1"]
            + ["--mass", "300"],
            "mass 300.0 kg is implausible",
        ),
        (
            ["--photo", "{photo}", "--describe", "a", "--shape", "container"]
            + ["--size", "0.1,0.1,0.1", "--mass", "0.2", "--opening", "0.08"],
            "add --container",
        ),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(
    tmp_path: Path, ycb_root: Path, arguments: list[str], message: str
) -> None:
    files = {
        "photo": str(_photo(tmp_path / "ok.png")),
        "tiny": str(_photo(tmp_path / "tiny.png", size=(8, 8))),
        "missing": str(tmp_path / "nope.png"),
        "text": str(tmp_path / "notes.png"),
        "huge": str(tmp_path / "huge.png"),  # Pillow refuses this size
        "large": str(tmp_path / "large.png"),  # and warns at this one
        "over": str(tmp_path / "over.png"),  # beyond inon's limit only
    }
    (tmp_path / "notes.png").write_text("not a picture")
    for name, side in (("huge", 20_000), ("large", 10_000), ("over", 9_000)):
        (tmp_path / f"{name}.png").write_bytes(png_header(side, side))
    registry = tmp_path / "registry"
    filled = [a.format(**files) for a in arguments]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = CliRunner().invoke(
            app,
            ["objects", "add", "mug", *filled, "--registry", str(registry), "--root", str(ycb_root)]
            + ["--no-embed"],
        )
    assert not [w for w in caught if issubclass(w.category, Image.DecompressionBombWarning)]
    assert result.exit_code == 1, result.output
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (registry / "objects").exists() or not any((registry / "objects").iterdir())


def test_names_must_be_new_and_not_the_papers(
    tmp_path: Path, objects: ObjectTable, ycb_root: Path
) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    photo = _photo(tmp_path / "p.png")
    clash = "clashes with the paper's object '065-a_cups'"
    _refused(registry, ("065-a_cups", "065_A_CUPS"), clash, photo, objects)
    _refused(registry, ("has space", "a#b", "../up", ""), "must be 1-64 letters", photo, objects)
    registry.add("my-cup", photos=[photo], descriptions=["cup"], paper=objects)
    _refused(registry, ("My_Cup",), "already registered", photo, objects)
    result = CliRunner().invoke(
        app,
        ["objects", "add", "065-a_cups", "--photo", str(photo), "--describe", "cup"]
        + ["--registry", str(tmp_path / "r"), "--root", str(ycb_root), "--no-embed"],
    )
    assert result.exit_code == 1 and "clashes" in result.stderr


def test_a_folder_that_is_not_a_registry_is_refused(tmp_path: Path) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "thesis.tex").write_text("x")
    with pytest.raises(RegistryError, match="not an object registry"):
        ObjectRegistry.open(tmp_path / "busy", create=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(RegistryError, match="a file, not a folder"):
        ObjectRegistry.open(tmp_path / "file")
    (tmp_path / "fake").mkdir()
    (tmp_path / "fake" / REGISTRY_FILE).write_text('{"format": "other"}')
    with pytest.raises(RegistryError, match="not an inon-object-registry marker"):
        ObjectRegistry.open(tmp_path / "fake")
    with pytest.raises(RegistryError, match="no object registry here"):
        ObjectRegistry.open(tmp_path / "absent")
    result = CliRunner().invoke(app, ["objects", "list", "--registry", str(tmp_path / "busy")])
    assert result.exit_code == 1 and "not an object registry" in result.stderr


def test_the_default_folder_is_per_user_and_the_env_var_chooses_another(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("INON_OBJECTS", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert default_registry_dir() == tmp_path / "xdg" / "inon" / "objects"
    assert len(ObjectRegistry.open()) == 0  # absent default: an empty registry
    monkeypatch.setenv("INON_OBJECTS", str(tmp_path / "mine"))
    assert ObjectRegistry.open().path == tmp_path / "mine"


def test_a_failing_check_leaves_the_registry_untouched(
    tmp_path: Path, objects: ObjectTable
) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)

    def refuse(info: object) -> None:
        raise RegistryError("cannot embed")

    with pytest.raises(RegistryError, match="cannot embed"):
        registry.add(
            "mug",
            photos=[_photo(tmp_path / "p.png")],
            descriptions=["mug"],
            paper=objects,
            check=refuse,
        )
    assert len(registry) == 0
    assert not (registry.objects_dir).exists() or not list(registry.objects_dir.iterdir())


def test_registered_names_resolve_with_the_papers(
    tmp_path: Path, ycb_root: Path, objects: ObjectTable
) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    photo = _photo(tmp_path / "p.png")
    registry.add(
        "lab_bin", photos=[photo], descriptions=["grey bin"], paper=objects, container=True
    )
    table = known_objects(ycb_root, registry)
    assert len(table) == len(objects) + 1
    info = table.resolve("lab_bin")
    assert info.is_container and info.fold == "" and info.expressions == (("grey", "bin"),)
    assert resolve_typed_name("lab_bin", table.names) == "lab_bin"
    assert resolve_typed_name("065-a_cups", table.names) == "065-a_cups"
    # more photos of a paper object: its table entry lists the paper's photo, then these
    extra = registry.add_photos("065-a_cups", [_photo(tmp_path / "q.png", 3)], paper=objects)
    assert extra.extends_paper_object
    cups = known_objects(ycb_root, registry).resolve("065-a_cups")
    assert cups.image_paths[0] == objects.resolve("065-a_cups").image_paths[0]
    assert len(cups.image_paths) == 2 and cups.fold == objects.resolve("065-a_cups").fold
    more = registry.add_photos("lab_bin", [_photo(tmp_path / "r.png", 4)], paper=objects)
    assert len(more.photos) == 2 and more.descriptions == ("grey bin",)


def test_geometry_becomes_a_simulator_catalog_entry(tmp_path: Path, objects: ObjectTable) -> None:
    from inon.objects.catalog import read_catalog_file

    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    photo = _photo(tmp_path / "p.png")
    register_bin_block_and_shapeless(registry, objects, photo, shapeless="no_shape")
    path = registry.write_sim_catalog()
    assert path is not None
    catalog = read_catalog_file(path)
    assert set(catalog.names) == {"lab_bin", "widget"}
    bin_model = catalog.resolve("lab_bin")
    assert bin_model.opening is not None
    assert bin_model.opening.inner_radius == pytest.approx(0.095)
    low, high = catalog.resolve("widget").bounds()
    assert [h - lo for lo, h in zip(low, high, strict=True)] == pytest.approx([0.04, 0.03, 0.02])


def test_tokenize_keeps_the_papers_expressions(objects: ObjectTable) -> None:
    for info in objects:
        for expression in info.expressions:
            assert tokenize(" ".join(expression)) == expression


def test_names_that_read_as_a_papers_object_are_refused(
    tmp_path: Path, objects: ObjectTable
) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    photo = _photo(tmp_path / "p.png")
    clash = "clashes with the paper's object '062_dice'"
    clashing = ("062.dice", "062_dice.", "62-Dice", "062..dice")
    _refused(registry, clashing, clash, photo, objects, "dice")
    registry.add("my.cup", photos=[photo], descriptions=["cup"], paper=objects)
    _refused(registry, ("my_cup",), "already registered", photo, objects)


def _add_at_once(registry: str, name: str, photo: str, root: str, barrier: Any) -> str:
    from inon.data import load_objects

    paper = load_objects(root)
    barrier.wait()
    try:
        ObjectRegistry.open(registry).add(
            name, photos=[photo], descriptions=["a cased thing"], paper=paper
        )
    except RegistryError as error:
        return error.reason
    return "added"


def test_two_names_that_differ_in_case_added_at_once_one_gets_in(
    tmp_path: Path, ycb_root: Path
) -> None:
    photo = str(_photo(tmp_path / "p.png"))
    registry = tmp_path / "r"
    ObjectRegistry.open(registry, create=True)
    context = multiprocessing.get_context("spawn")
    for round_ in range(3):
        with context.Manager() as manager:
            barrier = manager.Barrier(2)
            names = [f"Cased{round_}", f"cased{round_}"]
            with context.Pool(2) as pool:
                outcomes = pool.starmap(
                    _add_at_once, [(str(registry), n, photo, str(ycb_root), barrier) for n in names]
                )
        assert sorted(o == "added" for o in outcomes) == [False, True], outcomes
        assert any("already registered" in o for o in outcomes)
    assert len(ObjectRegistry.open(registry)) == 3


def test_a_killed_writers_staging_folder_is_removed_by_the_next_one(
    tmp_path: Path, objects: ObjectTable
) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    photo = _photo(tmp_path / "p.png")
    left = [registry.objects_dir / ".new-mug-x1y2", registry.objects_dir / ".old-cup-1-2"]
    for folder in left:
        (folder / "photos").mkdir(parents=True)
        (folder / "photos" / "0.png").write_bytes(photo.read_bytes())
    registry.add("mug", photos=[photo], descriptions=["mug"], paper=objects)
    assert sorted(p.name for p in registry.objects_dir.iterdir()) == ["mug"]
    assert registry.names == ("mug",)


def test_a_photo_is_read_up_to_a_bound(tmp_path: Path, objects: ObjectTable) -> None:
    registry = ObjectRegistry.open(tmp_path / "r", create=True)
    with pytest.raises(RegistryError, match="photo is larger than 64 MB"):
        registry.add("zeros", photos=["/dev/zero"], descriptions=["nothing"], paper=objects)
