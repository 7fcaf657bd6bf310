"""Writing results so that nothing is half-written: atomic files, locked folders, stores of case records.

This is the one place where flexbase writes to disk safely; every command's output goes through it.

* **Atomic files** (:func:`atomic`): a file is written under a temporary name
  in its own folder and renamed into place (:func:`os.replace`), so a reader
  sees the old file or the new one, never a mix, and a full disk leaves the
  old file (or none), never an empty or truncated one.
* **Sets of files** (:func:`publish`): the new files go to a temporary folder
  inside the target, then ``summary.json`` is removed, every other file
  renamed into place, earlier files of the set that this one does not write
  removed, and ``summary.json`` renamed in last: a folder with a
  ``summary.json`` always holds one complete set.  Ctrl-C while the files are
  written leaves nothing new; during the renames it is held back until they
  are done.
* **Locks** (:func:`lock_file`): ``fcntl.flock`` on a file, released when the
  process closes it or dies.  :func:`locked` holds a folder's
  ``.flexbase.lock`` (a second writer is refused with a one-line error);
  :class:`RecordStore` holds one lock per case.
* **Output paths** (:func:`check_out`): every ``--out`` (a folder or a file)
  checked before anything is computed: not empty, names and the whole path
  within the file system's limits (a file's name with the temporary prefix
  :func:`atomic` adds), an existing folder above it that can be written, no
  folder where a file belongs and no file where a folder belongs.  Names that
  become part of a path (a scenario's, a controller's) pass
  :func:`safe_name`.
* **Leftovers** (:func:`clean_stale`): temporary names carry the writer's
  host and process id; a process that was killed (``kill -9``) leaves them
  behind, and every output folder prepared later (:func:`prepare_dir`:
  the folder, its subfolders and its sibling folders) has those of dead
  processes of this host removed.  Those of live processes, or of other
  hosts sharing the folder, are left alone.
* **Record stores** (:class:`RecordStore`): a folder of JSON records, one
  ``<case_id>.json`` per finished case with the
  :func:`flexbase._jit.source_hash` of the code that made it, each written
  atomically, each with its lock ``<case_id>.lock``; the sweep and the
  benchmark store their cases there as they finish
  (:func:`flexbase.analysis.execute.run_stored`).
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import stat
import threading
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from ..errors import FlexbaseError

#: Lock file of a folder being written.
LOCK = ".flexbase.lock"
#: Name prefix of temporary files and folders: ``TMP + HOST@PID...`` (left over only by a killed process).
TMP = ".flexbase-tmp-"
_HOST = socket.gethostname()  # no "@" in a host name: the process id after it is unambiguous

_held: dict[Path, int] = {}  # folders this process holds the lock of -> the lock file's descriptor


def _tag() -> str:
    """This writer's part of a temporary name: host and process id (:func:`clean_stale` reads them back)."""
    return f"{TMP}{_HOST}@{os.getpid()}"


def _alive(pid: int) -> bool:
    """Process ``pid`` of this host exists (a zombie or another user's process counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: Bytes a folder output's path leaves for what is written inside it (``cases/<id>.json`` under a temporary name).
_INSIDE = 160
#: Longest name :func:`safe_name` returns (characters; ASCII, so bytes too).
MAX_NAME = 100


def safe_name(name) -> str:
    """``name`` as one harmless path component: ASCII letters, digits and ``._+-`` (every other run of characters
    becomes ``_``), no leading or trailing ``.`` or ``_`` (so never ``..`` or a hidden name), at most :data:`MAX_NAME`
    characters (a longer one is cut and ends in a hash of the whole), ``unnamed`` if nothing is left.

    The one function through which names (a scenario's, which a result folder's ``summary.json`` may set to
    anything, a controller's, a plant's) become part of an output path.

    Examples
    --------
    >>> safe_name("../../../../x"), safe_name("paper-fast (no gravity)"), safe_name("..")
    ('x', 'paper-fast_no_gravity', 'unnamed')
    """
    text = re.sub(r"[^A-Za-z0-9._+-]+", "_", str(name)).strip("._") or "unnamed"
    if len(text) > MAX_NAME:
        text = f"{text[:MAX_NAME - 9]}-{hashlib.sha1(str(name).encode('utf-8', 'surrogateescape')).hexdigest()[:8]}"
    return text


def _nearest(path: Path, field: str) -> tuple[Path, os.stat_result]:
    """The nearest of ``path`` and its parents that exists (links followed), with its status; a one-line error for a
    link loop, a link to nothing, a folder that cannot be searched."""
    probe = path
    while True:
        try:
            return probe, os.stat(probe)
        except OSError as exc:
            if exc.errno == errno.ENOENT and os.path.islink(probe):
                raise FlexbaseError(f"{field}: cannot use {path}: {probe} is a symbolic link to {os.readlink(probe)}, "
                                    "which does not exist") from None
            if exc.errno not in (errno.ENOENT, errno.ENOTDIR, errno.ENAMETOOLONG):  # a link loop, no search permission
                while _fails(probe.parent, exc.errno):  # name the link of the loop, the folder that cannot be searched
                    probe = probe.parent
                raise FlexbaseError(f"{field}: cannot use {path}: {probe}: {exc.strerror}") from None
            # missing, a file on the way, or a name too long (the caller checks the lengths): look further up
        if probe.parent == probe:  # the current folder is gone
            raise FlexbaseError(f"{field}: cannot use {path}: no folder above it exists")
        probe = probe.parent


def _fails(path: Path, code: int) -> bool:
    """Whether ``os.stat(path)`` fails with error number ``code``."""
    try:
        os.stat(path)
    except OSError as exc:
        return exc.errno == code
    return False


def check_out(out, kind: str = "folder", suffixes: tuple = (), what: str = "", field: str = "--out") -> Path:
    """Check an output path before anything is computed or written (nothing is created).

    Parameters
    ----------
    out : str or Path
        The path given.
    kind : str
        ``folder`` (created with its parents when written) or ``file`` (written by :func:`atomic` into a folder
        that exists).
    suffixes : tuple of str
        A file's allowed extensions (lower case, e.g. ``(".gif", ".mp4")``); empty: any.
    what : str
        What the file is, for the message (e.g. ``a still (--at)``).
    field : str
        The option named in the message.

    Returns
    -------
    Path

    Raises
    ------
    FlexbaseError
        ``FIELD: what is wrong; allowed: ...``: an empty path or one with a NUL character; a name or the whole path
        longer than the file system takes (a file's name with the temporary prefix of :func:`atomic`); a wrong
        extension; a file where a folder belongs or a folder (or a pipe, a device) where a file belongs; a missing
        folder for a file; a link loop or a dangling link on the way; a folder above it that cannot be written.
    """
    text = os.fspath(out)
    allowed = f"a {kind}" + (f" name ending in {' or '.join(suffixes)}" if suffixes else "")
    if not str(text).strip():
        raise FlexbaseError(f"{field}: must not be empty; allowed: {allowed}")
    if "\0" in str(text):
        raise FlexbaseError(f"{field}: {str(text)!r} contains a NUL character; allowed: {allowed}")
    path = Path(text)
    if suffixes and path.suffix.lower() not in suffixes:
        raise FlexbaseError(f"{field}: {what + ' ' if what else ''}must end in {' or '.join(suffixes)}, got "
                            f"{path.name!r}")
    top, status = _nearest(path, field)
    if not stat.S_ISDIR(status.st_mode) and (top != path or kind == "folder"):
        raise FlexbaseError(f"{field}: cannot create {path}: {top} is a file, not a folder")
    if kind == "file" and top == path and not stat.S_ISREG(status.st_mode):
        what_is = "a folder" if stat.S_ISDIR(status.st_mode) else "not a regular file (a pipe, socket or device)"
        raise FlexbaseError(f"{field}: {path} is {what_is}; allowed: {allowed}")
    if kind == "file" and top not in (path, path.parent):
        raise FlexbaseError(f"{field}: folder {path.parent} does not exist; allowed: a file in an existing folder")
    name_max, path_max = (os.pathconf(top, key) for key in ("PC_NAME_MAX", "PC_PATH_MAX"))
    prefix = len(os.fsencode(f"{_tag()}-{2**64}-")) if kind == "file" else 0  # atomic()'s temporary name
    inside = prefix if kind == "file" else _INSIDE
    for part in path.parts:
        size = len(os.fsencode(part))
        if size + (prefix if part == path.name else 0) > name_max:
            limit = name_max - (prefix if part == path.name else 0)
            raise FlexbaseError(f"{field}: the name {part[:24]}... is {size} bytes long; allowed: at most {limit} "
                                "bytes per name" + (" (the file system's limit less the temporary name's prefix)"
                                                    if part == path.name and prefix else ""))
    if len(os.fsencode(os.path.abspath(path))) + inside >= path_max:
        raise FlexbaseError(f"{field}: the path {str(path)[:40]}... is too long; allowed: at most "
                            f"{path_max - inside - 1} bytes (the file system's limit less room for the files inside "
                            "and their temporary names)" if kind == "folder" else
                            f"{path_max - inside - 1} bytes (the file system's limit less the temporary name's "
                            "prefix)")
    if stat.S_ISDIR(status.st_mode) and not os.access(top, os.W_OK | os.X_OK):
        raise FlexbaseError(f"{field}: cannot create {path}: {top} is not writable")
    return path


def clean_stale(folder: Path) -> int:
    """Remove the temporary files and folders in ``folder`` whose writer, a process of this host, is gone.

    Returns the number removed.  Names of other hosts, of live processes, and names that do not parse are
    left alone.
    """
    prefix, removed = f"{TMP}{_HOST}@", 0
    try:
        entries = [p for p in folder.iterdir() if p.name.startswith(prefix)]
    except OSError:  # not a folder, gone, unreadable: nothing of ours to clean
        return 0
    for path in entries:
        pid = path.name[len(prefix):].split("-", 1)[0]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
            removed += 1
        except FileNotFoundError:  # another process cleaned it meanwhile
            pass
    return removed


def _clean_around(path: Path) -> None:
    """:func:`clean_stale` in ``path``, its subfolders and its sibling folders (the default ``results/`` root)."""
    around = [path, *(p for p in _subfolders(path))]
    if path.parent != path:
        around += [p for p in _subfolders(path.parent) if p != path]
    for folder in around:
        clean_stale(folder)


def _subfolders(path: Path) -> list[Path]:
    try:
        return [p for p in path.iterdir() if p.is_dir() and not p.is_symlink() and not p.name.startswith(TMP)]
    except OSError:
        return []


def prepare_dir(out: str | Path) -> Path:
    """Create ``out`` (and parents), removing what killed writers left around it (:func:`clean_stale`);
    a one-line error if that is impossible."""
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot create {path}: {exc.strerror}") from None
    _clean_around(path)
    return path


def lock_file(path: Path, wait: bool) -> int | None:
    """Take the lock of file ``path`` (flock, created if missing): the open file that holds it (close it to release),
    or None if another process (or another open file of this one) holds it and ``wait`` is false.

    Raises
    ------
    FlexbaseError
        ``--out: cannot write in ...`` when ``path`` cannot be opened (a folder in its place, no permission).
    """
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot write in {path.parent}: {path.name}: {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


@contextmanager
def locked(out: str | Path):
    """Create folder ``out`` and hold its lock while the block runs (re-entrant within one process).

    A folder this call created is removed again if nothing was written in it.

    Yields
    ------
    Path
        The folder.

    Raises
    ------
    FlexbaseError
        ``--out: ... is being written by another flexbase process`` when
        another process holds the lock (it is not waited for), or the folder
        cannot be created or written.
    """
    created = not Path(out).exists()
    path = prepare_dir(out)
    key = path.resolve()
    if key in _held:
        yield path
        return
    fd = lock_file(path / LOCK, wait=False)
    if fd is None:
        raise FlexbaseError(f"--out: {path} is being written by another flexbase process (it holds {path / LOCK}); "
                            "allowed: wait for it to finish, or another folder")
    _held[key] = fd
    try:
        yield path
    finally:
        del _held[key]
        if created and [p.name for p in path.iterdir()] == [LOCK]:  # nothing was written: leave no folder
            (path / LOCK).unlink()
            path.rmdir()
        os.close(fd)  # releases the lock


@contextmanager
def atomic(path: str | Path):
    """Yield a temporary name in ``path``'s folder (same extension); renamed to ``path`` when the block succeeds.

    The name is the writer's own (host, process and thread), so two writers of one file never share it: the last
    rename wins and neither fails.  A write that fails (a full disk) leaves ``path`` as it was, and is a one-line
    error naming it.
    """
    path = Path(path)
    tmp = path.with_name(f"{_tag()}-{threading.get_ident()}-{path.name}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot write {path}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic`)."""
    with atomic(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path: str | Path, value, indent: int | None = 2) -> None:
    """Write ``value`` as JSON (a final newline) to ``path`` atomically (:func:`atomic`)."""
    write_text(path, json.dumps(value, indent=indent) + "\n")


@contextmanager
def _sigint_held():
    """Hold Ctrl-C (SIGINT) back while the block runs, then raise KeyboardInterrupt if one came (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def publish(folder: Path, writers: dict, replaces: tuple = ()) -> None:
    """Write a set of files into ``folder`` as one (module docstring).

    Parameters
    ----------
    folder : Path
        An existing folder (hold its :func:`locked` lock).
    writers : dict
        File name -> ``write(path)``; ``summary.json``, if among them, is renamed in last.
    replaces : sequence of str
        Earlier files of the same kind: removed unless this set writes them.
    """
    tmp = folder / _tag()
    tmp.mkdir()
    try:
        try:
            for name, write in writers.items():
                write(tmp / name)
        except OSError as exc:
            raise FlexbaseError(f"--out: cannot write in {folder}: {exc.strerror or exc}") from None
        order = sorted(writers, key=lambda name: name == "summary.json")
        with _sigint_held():
            gone = [name for name in replaces if name not in writers]
            for name in (["summary.json"] if "summary.json" in writers else []) + gone:
                (folder / name).unlink(missing_ok=True)
            for name in order:
                os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


#: Kinds of JSON value a stored summary declares for its keys: name -> check.
KINDS = {
    "string": lambda v: isinstance(v, str),
    "bool": lambda v: isinstance(v, bool),
    "number": _number,
    "number or null": lambda v: v is None or _number(v),
    "numbers": lambda v: isinstance(v, list) and all(map(_number, v)),
    "numbers or nulls": lambda v: isinstance(v, list) and all(x is None or _number(x) for x in v),
    "intervals": lambda v: isinstance(v, list) and all(isinstance(p, list) and len(p) == 2 and all(map(_number, p))
                                                       for p in v),
    "object or null": lambda v: v is None or isinstance(v, dict) and all(isinstance(k, str) for k in v),
    "named numbers": lambda v: isinstance(v, dict) and all(isinstance(k, str) and _number(x) for k, x in v.items()),
    "tables of named numbers": lambda v: isinstance(v, dict) and all(
        isinstance(t, dict) and all(isinstance(k, str) and _number(x) for k, x in t.items()) for t in v.values()),
    "matrix or null": lambda v: v is None or isinstance(v, list) and all(isinstance(r, list) and all(map(_number, r))
                                                                         for r in v),
}


def conforms(values, kinds: dict[str, str]) -> bool:
    """Whether ``values`` is a JSON object with exactly the keys of ``kinds`` (key -> a name of :data:`KINDS`), each
    value of its kind."""
    return isinstance(values, dict) and values.keys() == kinds.keys() and all(
        KINDS[kind](values[key]) for key, kind in kinds.items()
    )


class RecordStore:
    """A folder of case records: ``<case_id>.json``, each written atomically, each with its lock ``<case_id>.lock``.

    A record is a JSON object ``{"case_id", "summary", "error", "source"}``:
    ``summary`` an object (``error`` None) or None (``error`` a one-line
    string); ``source`` the :func:`flexbase._jit.source_hash` of the code that
    made it.

    Parameters
    ----------
    folder : Path
        Created if missing.
    source : str
        This code's source hash: a record of other code is not taken as stored.
    valid : callable, optional
        ``valid(summary) -> bool``: a summary of the kind this store holds
        (every field its user reads, with its type); other records count as
        unreadable.
    """

    def __init__(self, folder: str | Path, source: str, valid: Callable[[dict], bool] | None = None):
        self.folder = prepare_dir(folder)
        self.source = source
        self.valid = valid or (lambda summary: True)

    def path(self, case_id: str) -> Path:
        """The record file of ``case_id``."""
        return self.folder / f"{case_id}.json"

    def read(self, case_id: str) -> tuple[str, dict | None]:
        """A stored record and what it is.

        Returns
        -------
        kind : str
            ``missing``; ``unreadable`` (not UTF-8 JSON, not an object with
            this ``case_id`` and either a ``summary`` that ``valid`` accepts or
            an ``error``); ``other-source`` (made by other flexbase code, or
            without ``source``); or ``stored``.
        record : dict or None
            The record when ``kind`` is ``stored``.
        """
        try:
            record = json.loads(self.path(case_id).read_text(encoding="utf-8"))
        except FileNotFoundError:
            return "missing", None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return "unreadable", None
        if not (
            isinstance(record, dict)
            and record.get("case_id") == case_id
            and (
                isinstance(record.get("summary"), dict)
                and record.get("error") is None
                and self.valid(record["summary"])
                or record.get("summary", 0) is None
                and isinstance(record.get("error"), str)
            )
        ):
            return "unreadable", None
        return ("stored", record) if record.get("source") == self.source else ("other-source", None)

    def scan(self, case_ids) -> tuple[dict[str, dict], dict[str, int]]:
        """The stored records of ``case_ids`` made by this code (case_id -> record), and how many files were of each
        other kind (``unreadable``, ``other-source``; missing ones are not counted).

        Raises
        ------
        FlexbaseError
            A folder (or anything but a file) stands where a case's record or lock belongs: it could never be
            written, so nothing runs.
        """
        out, kinds = {}, {"unreadable": 0, "other-source": 0}
        for case_id in case_ids:
            for path in (self.path(case_id), self.folder / f"{case_id}.lock"):
                if path.is_dir() or (path.exists() and not path.is_file()):
                    raise FlexbaseError(f"--out: {path} is not a file; allowed: the case files flexbase writes there "
                                        "(remove it, and the case runs again)")
            kind, record = self.read(case_id)
            if kind == "stored":
                out[case_id] = record
            elif kind != "missing":
                kinds[kind] += 1
        return out, kinds

    def lock(self, case_id: str, wait: bool) -> int | None:
        """Take ``<case_id>.lock`` (:func:`lock_file`): the open file that holds it, or None if another holds it."""
        return lock_file(self.folder / f"{case_id}.lock", wait)

    def write(self, record: dict) -> None:
        """Store a record atomically (a reader never sees half a file)."""
        write_json(self.path(record["case_id"]), record, indent=None)

    def fresh(self, case_id: str, before: dict | None) -> dict | None:
        """The record of ``case_id`` stored by another process since ``before`` (the record read earlier, or None)
        was read, or None (a record equal to ``before``, such as the same error again, counts as not stored)."""
        kind, record = self.read(case_id)
        return record if kind == "stored" and record != before else None
