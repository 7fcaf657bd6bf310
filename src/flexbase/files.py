"""Input files: TOML reading, a run's summary.json and the files shipped in ``flexbase/data`` (robots, scenarios and
sweeps read them)."""

from __future__ import annotations

import json
import os
import stat
from importlib import resources
from pathlib import Path

from .errors import FlexbaseError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, from PyPI
    import tomli as tomllib


#: Largest input description file flexbase reads (a robot or scenario TOML, a URDF) [bytes]; the largest URDF of
#: example-robot-data is about 0.2 MB.
MAX_INPUT_BYTES = 16 * 2**20


def read_input(path: Path, field: str, kind: str, max_bytes: int | None = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the input file ``path`` (a ``kind`` file, e.g. ``.toml``), refused unless it is a regular file of
    at most ``max_bytes`` (None: any size, for a table such as a log, whose length only the disk bounds).

    A FIFO, a device (``/dev/zero``) or a folder is refused before anything is read (the file is opened without
    blocking and checked), so nothing waits for a writer or reads without end.

    Raises
    ------
    FlexbaseError
        Naming ``field``: a missing, unreadable, non-regular or too large file.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise FlexbaseError(f"{field}: file not found: {path}") from None
    except OSError as exc:  # no permission, a symlink loop, a name too long
        raise FlexbaseError(f"{field}: cannot read {path}: {exc.strerror or exc}; allowed: a readable {kind} file") \
            from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        what = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a pipe, socket or device)"
        raise FlexbaseError(f"{field}: {path} is {what}; allowed: a {kind} file")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read() if max_bytes is None else fh.read(max_bytes + 1)
        except OSError as exc:
            raise FlexbaseError(f"{field}: cannot read {path}: {exc.strerror or exc}") from None
    if max_bytes is not None and len(data) > max_bytes:
        raise FlexbaseError(
            f"{field}: {path} is larger than {max_bytes / 2**20:g} MiB; allowed: a {kind} file of at most "
            f"{max_bytes / 2**20:g} MiB"
        )
    return data


def read_toml(path: Path, field: str) -> dict:
    """Parse a TOML file (read by :func:`read_input`); a missing or malformed file is a one-line error naming
    ``field``."""
    data = read_input(path, field, ".toml")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FlexbaseError(f"{field}: {path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise FlexbaseError(
            f"{field}: {path} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
            "allowed: a TOML file in UTF-8"
        ) from None


def read_summary(path: str | Path, field: str = "RESULT_DIR") -> dict:
    """A run's summary.json (a JSON object); a one-line error naming ``field`` and the file if it is not one."""
    path = Path(path)
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:  # no permission, a folder in its place
        raise FlexbaseError(f"{field}: cannot read {path}: {exc.strerror or exc}; allowed: a summary.json written by "
                            "flexbase run") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FlexbaseError(
            f"{field}: {path} is not valid JSON ({exc}); allowed: a summary.json written by flexbase run"
        ) from None
    if not isinstance(summary, dict):
        raise FlexbaseError(
            f"{field}: {path} holds {type(summary).__name__}, not a JSON object; allowed: a summary.json written by "
            "flexbase run"
        )
    return summary


def shipped_files(folder: str) -> dict[str, Path]:
    """The TOML files shipped in ``flexbase/data/<folder>``, by name (file stem)."""
    root = resources.files("flexbase") / "data" / folder
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".toml")}


def named_or_path(spec: str | Path, field: str, folder: str) -> Path:
    """The shipped file called ``spec`` in ``data/<folder>``, or ``spec`` as a path to a .toml file."""
    shipped = shipped_files(folder)
    if str(spec) in shipped:
        return shipped[str(spec)]
    path = Path(spec)
    if path.is_dir():
        raise FlexbaseError(
            f"{field}: {path} is a folder; allowed: {', '.join(sorted(shipped))} or a path to a .toml file"
        )
    if path.suffix != ".toml":
        raise FlexbaseError(
            f"{field}: unknown {str(spec)!r}; allowed: {', '.join(sorted(shipped))} or a path to a .toml file"
        )
    return path
