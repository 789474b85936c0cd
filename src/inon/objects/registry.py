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
import json
import os
import re
import shutil
import string
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inon._io import remove_stale_temporaries, write_json
from inon.errors import echo
from inon.objects.errors import RegistryError, closest_names
from inon.objects.geometry import Geometry
from inon.objects.photos import read_photo
from inon.objects.table import ObjectInfo, ObjectTable

ENV_VAR = "INON_OBJECTS"
REGISTRY_FILE = "registry.json"
REGISTRY_FORMAT = "inon-object-registry"
REGISTRY_VERSION = 1
ENTRY_FILE = "object.json"
ENTRY_FORMAT = "inon-object"

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")
_KEY_SEPARATORS = re.compile(r"[\s\-_.]+")
_LEADING_ZEROS = re.compile(r"^0+(?=\d)")
LOCK_FILE = ".lock"
# The hidden folders of a writer at work: an entry being built, replaced or removed.
_LEFTOVER = re.compile(r"^\.(new|old|removed)-")
REGISTERED_ID_BASE = 10_000  # object ids of registered objects start here (the paper's: 0..89)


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
