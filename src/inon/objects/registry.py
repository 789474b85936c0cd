"""The user's object registry: objects beyond the paper's 90, with photos, descriptions, a
container flag and optionally geometry for the simulator.

A registry is a folder (chosen by `--registry`, else $INON_OBJECTS, else
$XDG_DATA_HOME/inon/objects, else ~/.local/share/inon/objects):

    registry.json                    {"format": "inon-object-registry", "format_version": 1}
    objects/<NAME>/object.json       the entry (see `RegisteredObject`)
    objects/<NAME>/photos/<k>.<ext>  copies of the photos (their sha256 in the entry)
    embeddings/<encoder>/<hash>.npy  cached embeddings (`inon.features.EmbeddingCache`)

An entry is built in a hidden temporary folder and renamed into place, and removed by
renaming it away first, so the registry never holds half an object. An entry of a paper
object holds only extra photos for it (`add_photos`): its vision embedding is then the mean
over the paper's photo and these.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import json
import math
import os
import re
import shutil
import string
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from inon._io import remove_stale_temporaries, write_json
from inon._pil import to_rgb
from inon.data.objects import ObjectInfo, ObjectTable
from inon.errors import InonError, echo

ENV_VAR = "INON_OBJECTS"
REGISTRY_FILE = "registry.json"
REGISTRY_FORMAT = "inon-object-registry"
REGISTRY_VERSION = 1
ENTRY_FILE = "object.json"
ENTRY_FORMAT = "inon-object"

Shape = Literal["box", "cylinder", "sphere", "container"]
SHAPES: tuple[str, ...] = ("box", "cylinder", "sphere", "container")
MATERIALS: tuple[str, ...] = ("matte", "plastic", "glossy", "metal", "transparent")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")
_MIN_PHOTO_SIDE = 16
MAX_PHOTO_BYTES = 64 * 1024 * 1024  # read no further: a photo is a few MB
# 8000 x 8000: above any phone camera's photo, far below what fills memory when decoded.
MAX_PHOTO_PIXELS = 64_000_000
_MIN_SIZE_M, _MAX_SIZE_M = 0.002, 1.5  # a tabletop object; beyond is a unit mistake
_MIN_MASS_KG, _MAX_MASS_KG = 0.001, 25.0
_KEY_SEPARATORS = re.compile(r"[\s\-_.]+")
_LEADING_ZEROS = re.compile(r"^0+(?=\d)")
LOCK_FILE = ".lock"
# The hidden folders of a writer at work: an entry being built, replaced or removed.
_LEFTOVER = re.compile(r"^\.(new|old|removed)-")
REGISTERED_ID_BASE = 10_000  # object ids of registered objects start here (the paper's: 0..89)


class RegistryError(InonError):
    """A registry folder, entry or input (photo, description, name, geometry) that is not valid."""


def default_registry_dir() -> Path:
    """$INON_OBJECTS, else $XDG_DATA_HOME/inon/objects, else ~/.local/share/inon/objects."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    data_home = os.environ.get("XDG_DATA_HOME")
    base = Path(data_home).expanduser() if data_home else Path.home() / ".local" / "share"
    return base / "inon" / "objects"


def name_key(name: str) -> str:
    """What two names must not share to be told apart: lower case, every run of spaces, '-',
    '_' and '.' one '_', none at the ends, no leading zeros ('062.dice', '62_Dice.' and
    '062_dice' are one name)."""
    key = _KEY_SEPARATORS.sub("_", name.strip().lower()).strip("_")
    return _LEADING_ZEROS.sub("", key)


def tokenize(description: str) -> tuple[str, ...]:
    """'Small, blue mug!' -> ('small', 'blue', 'mug'): lower case, split on spaces, the
    punctuation around words dropped (the paper's expressions are such token lists)."""
    words = (word.strip(string.punctuation) for word in description.lower().split())
    return tuple(word for word in words if word)


@dataclass(frozen=True)
class Geometry:
    """What the simulator needs to build the object (sizes in metres, mass in kg).

    size: box: x, y, z; cylinder and sphere: diameter, diameter, height; container (a hollow
    vessel): outer diameter at the rim, at the bottom, and height. opening: a container's
    inner diameter at the rim (the walls are half the difference to the rim's)."""

    shape: Shape
    size: tuple[float, float, float]
    mass: float
    opening: float | None = None
    material: str = "plastic"
    color: tuple[float, float, float] = (0.6, 0.6, 0.6)

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise RegistryError(f"shape {self.shape!r} is not one of {', '.join(SHAPES)}")
        if len(self.size) != 3:
            raise RegistryError(f"size needs three numbers (metres), got {list(self.size)}")
        for value in self.size:
            if not (math.isfinite(value) and _MIN_SIZE_M <= value <= _MAX_SIZE_M):
                raise RegistryError(
                    f"size {value} m is implausible for a tabletop object (must be in "
                    f"[{_MIN_SIZE_M}, {_MAX_SIZE_M}] m; sizes are in metres)"
                )
        if not (math.isfinite(self.mass) and _MIN_MASS_KG <= self.mass <= _MAX_MASS_KG):
            raise RegistryError(
                f"mass {self.mass} kg is implausible (must be in [{_MIN_MASS_KG}, "
                f"{_MAX_MASS_KG}] kg)"
            )
        if self.material not in MATERIALS:
            raise RegistryError(f"material {self.material!r} is not one of {', '.join(MATERIALS)}")
        if len(self.color) != 3 or not all(0 <= c <= 1 for c in self.color):
            raise RegistryError(f"colour must be three numbers in [0, 1], got {list(self.color)}")
        if self.shape == "container":
            if self.opening is None:
                raise RegistryError("a container needs --opening (inner diameter at the rim, m)")
            top, bottom, height = self.size
            if not _MIN_SIZE_M <= self.opening < top:
                raise RegistryError(
                    f"opening {self.opening} m must be smaller than the rim's outer diameter "
                    f"{top} m"
                )
            wall = (top - self.opening) / 2
            if 2 * wall >= min(top, bottom) / 2 or height <= 0.004:
                raise RegistryError(
                    f"a container of rim {top} m, bottom {bottom} m and opening "
                    f"{self.opening} m has walls too thick to hold anything"
                )
        elif self.opening is not None:
            raise RegistryError(f"only a container has an opening (shape is {self.shape})")

    def catalog_entry(self, name: str) -> dict[str, Any]:
        """This object as an `inon.sim.catalog` entry."""
        x, y, z = self.size
        shape: dict[str, Any]
        if self.shape == "box":
            shape = {"type": "box", "size": [x, y, z]}
        elif self.shape == "cylinder":
            shape = {"type": "cylinder", "radius": max(x, y) / 2, "height": z}
        elif self.shape == "sphere":
            shape = {"type": "sphere", "radius": max(x, y, z) / 2}
        else:
            assert self.opening is not None
            wall = (x - self.opening) / 2
            shape = {
                "type": "container",
                "top_radius": x / 2,
                "bottom_radius": y / 2,
                "height": z,
                "wall": wall,
                "bottom": min(max(wall, 0.003), z / 4),
            }
        return {
            "name": name,
            "shape": shape,
            "mass": self.mass,
            "colors": [list(self.color)],
            "material": self.material,
            "source": "registered with `inon objects add` (the user's measurements)",
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "shape": self.shape,
            "size": list(self.size),
            "mass": self.mass,
            "opening": self.opening,
            "material": self.material,
            "color": list(self.color),
        }

    @classmethod
    def from_json(cls, raw: Any) -> Geometry:
        if not isinstance(raw, dict):
            raise RegistryError(f"geometry must be an object, got {raw!r}")
        try:
            return cls(
                shape=raw["shape"],
                size=tuple(float(v) for v in raw["size"]),  # type: ignore[arg-type]
                mass=float(raw["mass"]),
                opening=None if raw.get("opening") is None else float(raw["opening"]),
                material=str(raw.get("material", "plastic")),
                color=tuple(float(v) for v in raw.get("color", (0.6, 0.6, 0.6))),  # type: ignore[arg-type]
            )
        except (KeyError, TypeError, ValueError) as error:
            raise RegistryError(f"malformed geometry: {error!r}") from error


@dataclass(frozen=True)
class RegisteredObject:
    """One entry. For a paper object (`extends_paper_object`), only extra photos."""

    name: str
    photos: tuple[Path, ...]  # the registry's copies
    photo_sha256: tuple[str, ...]
    descriptions: tuple[str, ...]  # as typed
    is_container: bool
    geometry: Geometry | None
    extends_paper_object: bool = False
    added: str = ""

    @property
    def expressions(self) -> tuple[tuple[str, ...], ...]:
        return tuple(tokenize(d) for d in self.descriptions)

    def to_json(self, folder: Path) -> dict[str, Any]:
        return {
            "format": ENTRY_FORMAT,
            "format_version": REGISTRY_VERSION,
            "name": self.name,
            "extends_paper_object": self.extends_paper_object,
            "descriptions": list(self.descriptions),
            "container": self.is_container,
            "photos": [
                {"file": str(p.relative_to(folder)), "sha256": s}
                for p, s in zip(self.photos, self.photo_sha256, strict=True)
            ],
            "geometry": None if self.geometry is None else self.geometry.to_json(),
            "added": self.added,
        }

    def summary(self) -> dict[str, Any]:
        """What `inon objects list/show` prints."""
        return {
            "name": self.name,
            "extends_paper_object": self.extends_paper_object,
            "container": self.is_container,
            "descriptions": list(self.descriptions),
            "photos": [str(p) for p in self.photos],
            "geometry": None if self.geometry is None else self.geometry.to_json(),
            "added": self.added,
        }


def _too_many_pixels(declared: str) -> str:
    return (
        f"photo is {declared}, more than inon reads (at most {MAX_PHOTO_PIXELS:,} pixels, "
        "8000x8000): scale it down"
    )


def read_photo(path: Path) -> tuple[bytes, str]:
    """The photo's bytes and its file suffix; a file that is not a decodable image is an error."""
    from PIL import Image, UnidentifiedImageError  # here: the CLI's --help imports this module

    try:
        with path.open("rb") as handle:  # a size read from the file, never trusted
            data = handle.read(MAX_PHOTO_BYTES + 1)
    except FileNotFoundError as error:
        raise RegistryError("photo not found", path) from error
    except OSError as error:
        raise RegistryError(f"cannot read photo: {error.strerror}", path) from error
    if len(data) > MAX_PHOTO_BYTES:
        raise RegistryError(
            f"photo is larger than {MAX_PHOTO_BYTES // (1024 * 1024)} MB; a photo of an "
            "object needs far less (resize it)",
            path,
        )
    try:
        with warnings.catch_warnings():
            # Pillow's own check of the declared size warns, then fails, far above ours.
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as image:
                kind, size = (image.format or "").lower(), image.size
                if size[0] * size[1] > MAX_PHOTO_PIXELS:
                    raise RegistryError(_too_many_pixels(f"{size[0]}x{size[1]}"), path)
                image.load()  # decode every pixel: a truncated file fails here, not later
                to_rgb(image)
    except (Image.DecompressionBombWarning, Image.DecompressionBombError) as error:
        declared = re.search(r"\((\d+) pixels\)", str(error))
        count = f"{int(declared.group(1)):,} pixels" if declared else "too many pixels"
        raise RegistryError(_too_many_pixels(count), path) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise RegistryError(f"not an image that decodes: {error}", path) from error
    if min(size) < _MIN_PHOTO_SIDE:
        raise RegistryError(
            f"photo is {size[0]}x{size[1]} pixels; at least {_MIN_PHOTO_SIDE} a side is needed",
            path,
        )
    return data, {"jpeg": ".jpg", "mpo": ".jpg"}.get(kind, f".{kind or 'img'}")


class ObjectRegistry:
    """A registry folder (see the module docstring). `open` validates it."""

    def __init__(self, path: Path) -> None:
        self.path = path

    @classmethod
    def open(cls, path: str | Path | None = None, *, create: bool = False) -> ObjectRegistry:
        """The registry at `path` (default: `default_registry_dir()`).

        A folder that exists and is not a registry is an error; a folder that does not
        exist is created with `create`, else it reads as an empty registry when it is the
        default and is an error when named."""
        named = path is not None
        folder = Path(path).expanduser() if path is not None else default_registry_dir()
        marker = folder / REGISTRY_FILE
        if folder.exists() and not folder.is_dir():
            raise RegistryError("not an object registry (a file, not a folder)", folder)
        if marker.is_file():
            try:
                meta = json.loads(marker.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
                raise RegistryError(f"unreadable registry marker: {error}", marker) from error
            if not isinstance(meta, dict) or meta.get("format") != REGISTRY_FORMAT:
                raise RegistryError(f"not an {REGISTRY_FORMAT} marker", marker)
            if int(meta.get("format_version", 0)) > REGISTRY_VERSION:
                raise RegistryError("made by a newer inon; upgrade inon", marker)
            return cls(folder)
        if folder.is_dir() and any(p.name != LOCK_FILE for p in folder.iterdir()):
            raise RegistryError(
                f"not an object registry (no {REGISTRY_FILE}, and the folder is not empty)",
                folder,
            )
        if create:
            registry = cls(folder)
            with registry._locked():  # every write to a registry is made under its lock
                if not marker.is_file():
                    write_json(
                        marker, {"format": REGISTRY_FORMAT, "format_version": REGISTRY_VERSION}
                    )
            return registry
        if named and not folder.exists():
            raise RegistryError("no object registry here (add an object to create it)", folder)
        return cls(folder)  # empty: nothing registered yet

    @property
    def objects_dir(self) -> Path:
        return self.path / "objects"

    @property
    def embedding_cache_root(self) -> Path:
        """Where the registry's cached embeddings live (`EmbeddingCache(root)`)."""
        return self.path

    def _entry_dirs(self) -> list[Path]:
        if not self.objects_dir.is_dir():
            return []
        return sorted(p for p in self.objects_dir.iterdir() if p.is_dir() and p.name[0] != ".")

    def __iter__(self) -> Iterator[RegisteredObject]:
        return iter([self._read(folder) for folder in self._entry_dirs()])

    def __len__(self) -> int:
        return len(self._entry_dirs())

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(folder.name for folder in self._entry_dirs())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names

    def get(self, name: str) -> RegisteredObject:
        folder = self.objects_dir / name
        if not _NAME.match(name) or not (folder / ENTRY_FILE).is_file():
            from inon.data.errors import closest_names

            close = closest_names(name, self.names)
            hint = f"; registered: {', '.join(close)}" if close else ""
            raise RegistryError(f"no registered object {echo(name)}{hint}", self.path)
        return self._read(folder)

    def _read(self, folder: Path) -> RegisteredObject:
        path = folder / ENTRY_FILE
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
            if raw.get("format") != ENTRY_FORMAT or raw.get("name") != folder.name:
                raise RegistryError("not an entry of this object (format or name differ)", path)
            photos = tuple(folder / str(p["file"]) for p in raw["photos"])
            geometry = raw.get("geometry")
            return RegisteredObject(
                name=str(raw["name"]),
                photos=photos,
                photo_sha256=tuple(str(p["sha256"]) for p in raw["photos"]),
                descriptions=tuple(str(d) for d in raw["descriptions"]),
                is_container=bool(raw["container"]),
                geometry=None if geometry is None else Geometry.from_json(geometry),
                extends_paper_object=bool(raw.get("extends_paper_object", False)),
                added=str(raw.get("added", "")),
            )
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise RegistryError(f"unreadable registry entry: {error}", path) from error
        except (KeyError, TypeError, AttributeError) as error:
            raise RegistryError(f"malformed registry entry: {error!r}", path) from error

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the registry's lock (a file beside registry.json) while one writer checks a
        name and writes or removes an entry, so two writers never both take one name. Under
        it, the hidden folders a killed writer left (`_remove_leftovers`) are removed."""
        self.path.mkdir(parents=True, exist_ok=True)
        with open(self.path / LOCK_FILE, "a+b") as lock:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
            try:
                self._remove_leftovers()
                yield
            finally:
                fcntl.flock(lock.fileno(), fcntl.LOCK_UN)

    def _remove_leftovers(self) -> None:
        """Under the lock: the staging and trash folders and the temporary files of writers
        that died (every writer makes and removes them under the lock, so any found now is a
        dead one's)."""
        for folder in (self.path, self.path / "sim"):  # no other writer is at work now
            remove_stale_temporaries(folder, older_than_s=0.0)
        if not self.objects_dir.is_dir():
            return
        for folder in self.objects_dir.iterdir():
            if folder.is_dir() and _LEFTOVER.match(folder.name):
                shutil.rmtree(folder, ignore_errors=True)

    def _check_new_name(self, name: str, paper: ObjectTable) -> None:
        if not _NAME.match(name):
            raise RegistryError(
                f"object name {echo(name)} must be 1-64 letters, digits, '-', '_' or '.', starting "
                "with a letter or digit (no spaces, '#' or '/')"
            )
        key = name_key(name)
        for known in paper.names:
            if name_key(known) == key:
                raise RegistryError(
                    f"name {name!r} clashes with the paper's object {known!r} (it reads as "
                    "that name); choose another"
                )
        for known in self.names:
            if name_key(known) == key:
                raise RegistryError(
                    f"name {name!r} is already registered (as {known!r}); remove it first",
                    self.path,
                )

    def add(
        self,
        name: str,
        *,
        photos: Sequence[str | Path],
        descriptions: Sequence[str],
        paper: ObjectTable,
        container: bool = False,
        geometry: Geometry | None = None,
        check: Callable[[ObjectInfo], None] | None = None,
    ) -> RegisteredObject:
        """Register a new object. Everything is validated before anything is written;
        `check` (e.g. embedding it) runs on the would-be object before the entry is written,
        and an error it raises leaves the registry untouched."""
        self._check_new_name(name, paper)
        if not photos:
            raise RegistryError(f"object {name!r}: give at least one --photo")
        cleaned = [" ".join(d.split()) for d in descriptions]
        if not cleaned or not all(cleaned):
            raise RegistryError(f"object {name!r}: give at least one non-empty --describe")
        for text in cleaned:
            if not tokenize(text):
                raise RegistryError(f"object {name!r}: description {text!r} has no words")
        if geometry is not None and (geometry.shape == "container") != container:
            raise RegistryError(
                f"object {name!r}: a container's shape is 'container' (hollow, with an "
                "opening) and only a container has that shape; "
                + ("add --container" if geometry.shape == "container" else "use --shape container")
            )
        read = [read_photo(Path(p)) for p in photos]
        if check is not None:
            expressions = tuple(tokenize(d) for d in cleaned)
            check(ObjectInfo(-1, name, tuple(Path(p) for p in photos), expressions, container, ""))
        with self._locked():
            self._check_new_name(name, paper)  # again: another writer may have taken it
            return self._write(name, read, tuple(cleaned), container, geometry, extends=False)

    def add_photos(
        self, name: str, photos: Sequence[str | Path], *, paper: ObjectTable
    ) -> RegisteredObject:
        """More photos of a registered object, or of one of the paper's (its vision embedding
        becomes the mean over all its photos)."""
        if not photos:
            raise RegistryError(f"object {name!r}: give at least one --photo")
        read = [read_photo(Path(p)) for p in photos]
        with self._locked():
            return self._add_photos(name, read, paper)

    def _add_photos(
        self, name: str, read: list[tuple[bytes, str]], paper: ObjectTable
    ) -> RegisteredObject:
        if name in paper:
            existing = self._maybe(name)
            old = [] if existing is None else _photo_bytes(existing)
            info = paper.resolve(name)
            return self._write(name, old + read, (), info.is_container, None, extends=True)
        entry = self.get(name)
        return self._write(
            name,
            _photo_bytes(entry) + read,
            entry.descriptions,
            entry.is_container,
            entry.geometry,
            extends=False,
            replace=True,
            added=entry.added,
        )

    def _maybe(self, name: str) -> RegisteredObject | None:
        folder = self.objects_dir / name
        return self._read(folder) if (folder / ENTRY_FILE).is_file() else None

    def _write(
        self,
        name: str,
        photos: list[tuple[bytes, str]],
        descriptions: tuple[str, ...],
        container: bool,
        geometry: Geometry | None,
        *,
        extends: bool,
        replace: bool = False,
        added: str = "",
    ) -> RegisteredObject:
        """Build the entry in a hidden folder and rename it into place (atomically)."""
        if not (self.path / REGISTRY_FILE).is_file():
            ObjectRegistry.open(self.path, create=True)
        self.objects_dir.mkdir(parents=True, exist_ok=True)
        final = self.objects_dir / name
        if final.exists() and not (replace or extends):
            raise RegistryError(f"name {name!r} is already registered", self.path)
        staging = Path(tempfile.mkdtemp(prefix=f".new-{name}-", dir=self.objects_dir))
        try:
            (staging / "photos").mkdir()
            paths, digests = [], []
            for index, (data, suffix) in enumerate(photos):
                path = staging / "photos" / f"{index}{suffix}"
                path.write_bytes(data)
                paths.append(final / "photos" / path.name)
                digests.append(hashlib.sha256(data).hexdigest())
            entry = RegisteredObject(
                name=name,
                photos=tuple(paths),
                photo_sha256=tuple(digests),
                descriptions=descriptions,
                is_container=container,
                geometry=geometry,
                extends_paper_object=extends,
                added=added or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            )
            write_json(staging / ENTRY_FILE, entry.to_json(final))
            if final.exists():  # replacing: move the old entry away, then the new one in
                old = self.objects_dir / f".old-{name}-{os.getpid()}-{time.monotonic_ns()}"
                os.rename(final, old)
                os.rename(staging, final)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(staging, final)
        except OSError as error:
            shutil.rmtree(staging, ignore_errors=True)
            raise RegistryError(f"cannot write the entry: {error}", final) from error
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        return entry

    def remove(self, name: str) -> RegisteredObject:
        """Remove an entry (renamed away first, then deleted)."""
        entry = self.get(name)
        with self._locked():
            trash = self.objects_dir / f".removed-{name}-{os.getpid()}-{time.monotonic_ns()}"
            try:
                os.rename(self.objects_dir / name, trash)
            except OSError as error:
                raise RegistryError(f"cannot remove {name!r}: {error}", self.path) from error
            shutil.rmtree(trash, ignore_errors=True)
        return entry

    def object_table(self, paper: ObjectTable) -> ObjectTable:
        """The paper's objects (with any extra photos registered for them) and the registered
        ones, in one table: what every name lookup resolves against."""
        entries = {entry.name: entry for entry in self}
        infos: list[ObjectInfo] = []
        for info in paper:
            extra = entries.get(info.name)
            if extra is not None and extra.extends_paper_object:
                info = ObjectInfo(
                    info.id,
                    info.name,
                    info.image_paths + extra.photos,
                    info.expressions,
                    info.is_container,
                    info.fold,
                )
            infos.append(info)
        registered = [e for e in entries.values() if not e.extends_paper_object]
        for index, entry in enumerate(registered):
            if entry.name in paper:
                raise RegistryError(f"entry {entry.name!r} clashes with a paper object", self.path)
            infos.append(
                ObjectInfo(
                    REGISTERED_ID_BASE + index,
                    entry.name,
                    entry.photos,
                    entry.expressions,
                    entry.is_container,
                    "",  # in no paper fold
                )
            )
        return ObjectTable(infos, paper.root)

    def catalog_entries(self) -> list[dict[str, Any]]:
        """The registered objects with geometry, as simulator catalog entries."""
        return [e.geometry.catalog_entry(e.name) for e in self if e.geometry is not None]

    def write_sim_catalog(self) -> Path | None:
        """The registered objects with geometry as a simulator catalog file (`inon.sim`'s
        form), rewritten atomically under the registry; None when none has geometry."""
        entries = self.catalog_entries()
        if not entries:
            return None
        path = self.path / "sim" / "catalog.json"
        with self._locked():
            write_json(path, {"format": "inon-sim-catalog", "version": 1, "objects": entries})
        return path


def _photo_bytes(entry: RegisteredObject) -> list[tuple[bytes, str]]:
    out = []
    for path, digest in zip(entry.photos, entry.photo_sha256, strict=True):
        try:
            data = path.read_bytes()
        except OSError as error:
            raise RegistryError(f"registered photo unreadable: {error.strerror}", path) from error
        if hashlib.sha256(data).hexdigest() != digest:
            raise RegistryError("registered photo changed on disk (sha256 differs)", path)
        out.append((data, path.suffix))
    return out
