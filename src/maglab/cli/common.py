"""Helpers shared by the CLI command modules: output, JSON encoding, atomic file writing."""

import json
import os
import sys
import tempfile
from pathlib import Path

from maglab.jsonable import to_jsonable


def dumps(value):
    """JSON text of ``value`` (see :func:`to_jsonable`), indented for people."""
    return json.dumps(to_jsonable(value), indent=2, allow_nan=False)


def emit(args, result, render_text):
    """Print ``result`` as JSON when ``--json`` was given, else the text ``render_text(result)``."""
    if getattr(args, "json", False):
        sys.stdout.write(dumps(result) + "\n")
    else:
        sys.stdout.write(render_text(result).rstrip("\n") + "\n")


def add_json_flag(parser):
    """Add the ``--json`` flag every command has."""
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


_UMASK = os.umask(0)
os.umask(_UMASK)


def _temporary_copy(path, data):
    """A temporary file next to ``path`` holding ``data``, with the usual permissions; its path."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o666 & ~_UMASK)   # mkstemp makes 0600; give the file the usual permissions
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def write_files_atomic(files):
    """Write ``files`` (path -> bytes or str, str as UTF-8) all or none: every temporary file is written first,
    then all are renamed into place. On any error or interrupt (Ctrl-C) the temporary files are removed, and so
    are the files of this call that did not exist before; nothing is left half-written."""
    files = {Path(path): data.encode("utf-8") if isinstance(data, str) else data for path, data in files.items()}
    temporaries, created = {}, []
    try:
        for path, data in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            temporaries[path] = _temporary_copy(path, data)
        for path, tmp in temporaries.items():
            existed = path.exists()
            os.replace(tmp, path)
            if not existed:
                created.append(path)
    except BaseException:
        for path in [*temporaries.values(), *created]:
            Path(path).unlink(missing_ok=True)
        raise


def write_outputs(files, out, error):
    """:func:`write_files_atomic` of ``files`` into the folder ``out``; a failure (disk full, no permission)
    becomes one ``error`` (a MaglabError subclass) naming the folder."""
    try:
        write_files_atomic(files)
    except OSError as failure:
        raise error(f"Cannot write the outputs into '{out}': {failure.strerror or failure}.") from None


def write_bytes_atomic(path, data):
    """Write ``data`` (bytes) to ``path`` through a temporary file in the same folder, so nothing is half-written."""
    write_files_atomic({path: data})


def write_text_atomic(path, text):
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`write_files_atomic`)."""
    write_files_atomic({path: text})
