"""Input files: TOML reading and the files shipped in ``flexbase/data`` (robots, scenarios and sweeps read them)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import FlexbaseError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, from PyPI
    import tomli as tomllib


def read_toml(path: Path, field: str) -> dict:
    """Parse a TOML file; a missing or malformed file is a one-line error naming ``field``."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise FlexbaseError(f"{field}: file not found: {path}") from None
    except IsADirectoryError:
        raise FlexbaseError(f"{field}: {path} is a folder, not a .toml file") from None
    except tomllib.TOMLDecodeError as exc:
        raise FlexbaseError(f"{field}: {path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise FlexbaseError(
            f"{field}: {path} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
            "allowed: a TOML file in UTF-8"
        ) from None
    except OSError as exc:  # no permission, a device
        raise FlexbaseError(f"{field}: cannot read {path}: {exc.strerror or exc}") from None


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
