"""A multipart/form-data body, already read into memory, -> its text fields and its files.

The service reads a request's body whole (the upload limit bounds it) and splits it with
python-multipart's parser in one pass, the files kept as in-memory slices: cheaper per request
than a framework's form handling, which spools every file to a temporary file and introspects
the endpoint's signature on every call (a 64x48 prediction's own work is ~2 ms; the form
machinery cost as much again).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header

from inon.errors import echo
from inon.serve.errors import ServeError
from inon.serve.uploads import Upload

MAX_PARTS = 16  # a prediction has at most 6 fields and 5 files
MAX_FIELD_BYTES = 1024  # a text field (an object name, a number): refused as soon as longer
MAX_HEADER_BYTES = 1024  # a part's header (its name and file name)


@dataclass
class Form:
    """The text fields (name -> value) and the files (name -> `Upload`) of a form."""

    fields: dict[str, str] = field(default_factory=dict)
    files: dict[str, Upload] = field(default_factory=dict)


@dataclass
class _Part:
    headers: dict[bytes, bytes] = field(default_factory=dict)
    chunks: list[bytes] = field(default_factory=list)
    header_name: bytes = b""
    header_value: bytes = b""
    is_text: bool = False  # a field, not a file: its size is bounded while it is parsed
    size: int = 0


def multipart_boundary(content_type: str) -> bytes:
    """The boundary of a multipart/form-data Content-Type; a ServeError (415) otherwise."""
    kind, options = parse_options_header(content_type)
    if kind != b"multipart/form-data":
        shown = kind.decode("latin-1") or "none"
        raise ServeError(
            f"send the scans as multipart/form-data (the Content-Type was {shown})", status=415
        )
    boundary = options.get(b"boundary", b"")
    if not boundary:
        raise ServeError("the multipart/form-data Content-Type names no boundary", status=400)
    return boundary


def parse_form(body: bytes, content_type: str) -> Form:
    """The fields and files of a whole multipart/form-data body. A part without a name, a
    field sent twice, more than `MAX_PARTS` parts or a malformed body is a ServeError (400)."""
    parts: list[_Part] = []
    current = _Part()

    def on_part_begin() -> None:
        nonlocal current
        if len(parts) >= MAX_PARTS:
            raise ServeError(f"more than {MAX_PARTS} parts in the form", status=400)
        current = _Part()

    def on_header_field(data: bytes, start: int, end: int) -> None:
        current.header_name += data[start:end]
        if len(current.header_name) > MAX_HEADER_BYTES:
            raise ServeError(f"a part's header is longer than {MAX_HEADER_BYTES} bytes", status=400)

    def on_header_value(data: bytes, start: int, end: int) -> None:
        current.header_value += data[start:end]
        if len(current.header_value) > MAX_HEADER_BYTES:
            raise ServeError(f"a part's header is longer than {MAX_HEADER_BYTES} bytes", status=400)

    def on_headers_finished() -> None:
        _, options = parse_options_header(current.headers.get(b"content-disposition", b""))
        current.is_text = b"filename" not in options

    def on_header_end() -> None:
        current.headers[current.header_name.lower()] = current.header_value
        current.header_name, current.header_value = b"", b""

    def on_part_data(data: bytes, start: int, end: int) -> None:
        current.size += end - start
        if current.is_text and current.size > MAX_FIELD_BYTES:
            _, options = parse_options_header(current.headers.get(b"content-disposition", b""))
            name = options.get(b"name", b"").decode("utf-8", "replace")
            raise ServeError(
                f"{echo(name)}: a text field longer than {MAX_FIELD_BYTES} bytes "
                "(object names and numbers are short; scans are sent as files)",
                status=400,
            )
        current.chunks.append(data[start:end])

    def on_part_end() -> None:
        parts.append(current)

    parser = MultipartParser(
        multipart_boundary(content_type),
        {
            "on_part_begin": on_part_begin,
            "on_header_field": on_header_field,
            "on_header_value": on_header_value,
            "on_header_end": on_header_end,
            "on_headers_finished": on_headers_finished,
            "on_part_data": on_part_data,
            "on_part_end": on_part_end,
        },
    )
    try:
        parser.write(body)
        parser.finalize()
    except FormParserError as error:
        raise ServeError(f"malformed multipart/form-data body: {error}", status=400) from None
    if body and not parts:
        raise ServeError("malformed multipart/form-data body: no parts found", status=400)
    form = Form()
    for part in parts:
        _, options = parse_options_header(part.headers.get(b"content-disposition", b""))
        name = options.get(b"name", b"").decode("utf-8", "replace")
        if not name:
            raise ServeError("a part of the form has no name (Content-Disposition)", status=400)
        if name in form.fields or name in form.files:
            raise ServeError(f"{echo(name)}: given more than once", status=400)
        data = part.chunks[0] if len(part.chunks) == 1 else b"".join(part.chunks)
        filename = options.get(b"filename")
        if filename is None:
            try:
                form.fields[name] = data.decode("utf-8")
            except UnicodeDecodeError:
                raise ServeError(f"{name}: not UTF-8 text", status=400) from None
        elif filename or data:  # a browser sends an empty file input as filename=""
            label = filename.decode("utf-8", "replace")
            form.files[name] = Upload(name, label, io.BytesIO(data))
    return form
