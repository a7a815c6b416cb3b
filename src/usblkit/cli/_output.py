"""Safe output folders: every writing command writes only its own files, atomically.

The rule, in one place:

* A command writes into ``--out DIR`` only the files it produces. They are first written into a
  hidden staging folder (``DIR/.usblkit-staging-*``, or a sibling of ``DIR`` when ``DIR`` does
  not exist yet) and moved into place only when the whole run has succeeded: a folder that did
  not exist appears in one ``rename``; into an existing folder each file is renamed over its
  old version (each file is always either the old or the new one, never half written).
* ``DIR/.usblkit-manifest.json`` lists what usblkit wrote (path, size, SHA-256, command). A file
  may be replaced or removed only when that manifest lists it and its content is still what
  usblkit wrote; anything else in the folder is the user's and is never touched. The name is
  usblkit's only when usblkit wrote it: a file of that name whose content is not a manifest
  usblkit recognises (its exact layout, safe relative paths) is the user's, and the folder is
  refused, ``--force`` or not.
* ``--out`` must not be an existing file (or lie under one), and must be a new folder, an empty
  folder or a folder usblkit created. A non-empty folder that usblkit did not create is refused
  unless ``--force``, which lets usblkit add its files next to the user's but still never
  replaces or deletes a file usblkit did not write.
* A single named file (``--plot FILE``, ``--export FILE``) is replaced only when usblkit wrote
  it and it is unchanged since: usblkit records the size and SHA-256 of every such file it
  writes in its own state folder (:func:`state_dir`: ``$USBLKIT_STATE_DIR``, else
  ``$XDG_STATE_HOME/usblkit``, else ``~/.local/state/usblkit``), never in the file's folder,
  so that nothing but the file itself appears there.
* An interrupted or failed run removes its staging folder and leaves the previous output as it
  was. Ctrl-C during the final renames (milliseconds) is held back until they are done.
* :func:`prepare_output` checks all of this before any computation (the commands call it after
  validating their other inputs, with every file name they will write: ``expected``, and the
  sub-folders they own whole: ``trees``), so a refused ``--out`` or a name clash costs nothing
  and writes nothing. The names are checked once more just before the first rename.

Standard library only: this module is imported at CLI start-up.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from usblkit._files import public_mode, replacing

__all__ = [
    "MANIFEST",
    "InterruptedAfterWrite",
    "OutputTarget",
    "PlotTarget",
    "defer_sigint",
    "prepare_output",
    "prepare_plot",
    "state_dir",
    "written_by_usblkit",
]

MANIFEST = ".usblkit-manifest.json"
_STAGING = ".usblkit-staging-"
_FORMAT = 1


class InterruptedAfterWrite(KeyboardInterrupt):
    """Ctrl-C arrived while the outputs were being renamed into place; they are complete."""


#: How many outputs this process has moved into place (folders committed and single files):
#: a Ctrl-C that arrives *after* a commit (while the command still prints its summary) must
#: not say that the previous output is unchanged. :func:`commits` reads it.
_COMMITS = [0]


def commits() -> int:
    """The number of outputs committed so far in this process (see ``_COMMITS``)."""
    return _COMMITS[0]


#: How many SIGINTs :func:`raise_interrupt` has seen in this process. Python runs a signal
#: handler between two bytecodes of the main thread, which may be inside a weakref callback or
#: a ``__del__`` (the garbage collector freeing a Matplotlib figure, say): the
#: KeyboardInterrupt raised there is printed as "Exception ignored in ..." and the run goes on.
#: The commits check this count, so such a lost Ctrl-C still stops the run before its output
#: is moved into place.
_SIGINTS = [0]


def raise_interrupt(signum: int, frame: object) -> None:
    """SIGINT handler (installed by the ``usblkit`` entry point): count it, raise
    :class:`KeyboardInterrupt` (as Python's default handler does)."""
    _SIGINTS[0] += 1
    raise KeyboardInterrupt


def interrupts() -> int:
    """The number of SIGINTs :func:`raise_interrupt` has seen in this process."""
    return _SIGINTS[0]


def caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is a Ctrl-C in disguise: a KeyboardInterrupt is in its chain of causes
    (Python turns one raised while a class body runs ``__set_name__`` into a RuntimeError, and
    a C extension's module init into an ImportError), or a Ctrl-C was counted in this process
    (:func:`raise_interrupt`)."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return True
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return _SIGINTS[0] > 0


def _not_interrupted() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C arrived that the run did not stop for (see
    ``_SIGINTS``): nothing is committed after a Ctrl-C."""
    if _SIGINTS[0]:
        raise KeyboardInterrupt


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@contextlib.contextmanager
def defer_sigint() -> Iterator[list[int]]:
    """Hold back SIGINT inside the block; yield a list that records whether one arrived."""
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        signal.signal(signal.SIGINT, previous)


def _safe_rel(rel: object) -> bool:
    """Whether ``rel`` is a plain relative path inside a folder (no ``..``, not absolute)."""
    if not isinstance(rel, str) or not rel or "\\" in rel or "\x00" in rel:
        return False
    parts = rel.split("/")
    return not rel.startswith("/") and all(part not in ("", ".", "..") for part in parts)


def _valid_entry(entry: object) -> bool:
    if not isinstance(entry, dict):
        return False
    size, digest = entry.get("bytes"), entry.get("sha256")
    return (
        isinstance(size, int)
        and not isinstance(size, bool)
        and size >= 0
        and isinstance(digest, str)
        and len(digest) == 64
        and all(ch in "0123456789abcdef" for ch in digest)
        and isinstance(entry.get("command"), str)
    )


def _recognised(data: object) -> bool:
    """Whether ``data`` is a manifest usblkit wrote: its exact layout, safe relative paths."""
    if not isinstance(data, dict) or data.get("tool") != "usblkit":
        return False
    if data.get("format") != _FORMAT or not isinstance(data.get("created_folder"), bool):
        return False
    files, trees = data.get("files"), data.get("trees", [])
    if not isinstance(files, dict) or not isinstance(trees, list):
        return False
    return all(_safe_rel(rel) and _valid_entry(e) for rel, e in files.items()) and all(
        _safe_rel(t) and "/" not in t for t in trees
    )


def _load_manifest(folder: Path) -> tuple[dict[str, Any] | None, bool]:
    """``(manifest, foreign)``: the folder's manifest if usblkit wrote it; ``foreign`` when the
    name holds something else (a user's file, a folder, a link, a manifest changed by hand)."""
    path = folder / MANIFEST
    if not (path.exists() or path.is_symlink()):
        return None, False
    if path.is_symlink() or not path.is_file():
        return None, True
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, True
    if not _recognised(data):
        return None, True
    data.setdefault("trees", [])
    return data, False


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    return _load_manifest(folder)[0]


def _refuse_foreign_manifest(folder: Path, flag: str, shown: str) -> None:
    """One line for a folder whose ``.usblkit-manifest.json`` usblkit did not write."""
    if _load_manifest(folder)[1]:
        raise ValueError(
            f"{flag} {shown}: {MANIFEST!r} there is not a manifest usblkit wrote (usblkit keeps "
            "its record of its files under that name and never replaces a file it cannot "
            "recognise as its own); move it away or choose another folder"
        )


def _write_manifest(folder: Path, data: dict[str, Any]) -> None:
    with replacing(folder / MANIFEST, prefix=f"{MANIFEST}.") as tmp:
        Path(tmp).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def _new_manifest(created: bool) -> dict[str, Any]:
    from usblkit import __version__

    return {
        "tool": "usblkit",
        "format": _FORMAT,
        "version": __version__,
        "created_folder": created,
        "files": {},
        "trees": [],
    }


def _owned(manifest: dict[str, Any] | None, folder: Path, rel: str) -> bool:
    """True when ``folder/rel`` is listed in the manifest and still holds what usblkit wrote."""
    if manifest is None:
        return False
    if any(rel == t or rel.startswith(t + "/") for t in manifest.get("trees", [])):
        return True
    entry = manifest["files"].get(rel)
    if not isinstance(entry, dict):
        return False
    path = folder / rel
    try:
        return (
            not path.is_symlink()
            and path.is_file()
            and path.stat().st_size == entry.get("bytes")
            and (_sha256(path) == entry.get("sha256"))
        )
    except OSError:
        return False


def _first_file_ancestor(path: Path) -> Path | None:
    """The first existing non-folder among ``path``'s ancestors (``--out afile/sub``)."""
    for parent in [path, *path.parents]:
        if parent.exists() or parent.is_symlink():
            return None if parent.is_dir() else parent
    return None


def _nearest_existing(path: Path) -> Path:
    for parent in [path, *path.parents]:
        if parent.exists():
            return parent
    return Path(path.anchor or ".")


def _probe_writable(folder: Path, flag: str, shown: str) -> None:
    """Create and remove an empty temporary folder in ``folder`` to prove it is writable."""
    try:
        probe = tempfile.mkdtemp(prefix=_STAGING + "probe-", dir=folder)
        os.rmdir(probe)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"{flag} {shown}: cannot write in {str(folder)!r} ({reason})") from None


def _first_user_entry(folder: Path, manifest: dict[str, Any] | None) -> str | None:
    """The first entry of ``folder`` that usblkit did not write, or None (stops at the first)."""
    listed = set(manifest["files"]) if manifest else set()
    trees = set(manifest.get("trees", [])) if manifest else set()
    for root, dirs, files in os.walk(folder):
        rel_root = os.path.relpath(root, folder)
        rel_root = "" if rel_root == "." else rel_root.replace(os.sep, "/") + "/"
        dirs[:] = sorted(
            d for d in dirs if not (rel_root == "" and (d.startswith(_STAGING) or d in trees))
        )
        for name in sorted(files):
            rel = rel_root + name
            if rel == MANIFEST or (rel_root == "" and name.startswith(MANIFEST + ".")):
                continue
            if rel not in listed:
                return rel
        if not files and not dirs and rel_root:
            return rel_root.rstrip("/")
    return None


@dataclass
class OutputTarget:
    """The ``--out`` folder of one command run (made by :func:`prepare_output`)."""

    folder: Path
    command: str
    force: bool = False
    flag: str = "--out"
    expected: tuple[str, ...] = ()
    trees: tuple[str, ...] = ()
    _created_dirs: list[Path] = field(default_factory=list)

    @property
    def shown(self) -> str:
        return repr(str(self.folder))

    def check(self) -> None:
        """Refuse an unsafe folder with a one-line :class:`ValueError` (nothing is written)."""
        folder = self.folder
        blocker = _first_file_ancestor(folder)
        if blocker is not None:
            if blocker == folder:
                raise ValueError(
                    f"{self.flag} {self.shown} is an existing file; give a folder "
                    "(usblkit writes several files into it)"
                )
            raise ValueError(f"{self.flag} {self.shown}: {str(blocker)!r} is a file, not a folder")
        if not folder.exists():
            _probe_writable(_nearest_existing(folder), self.flag, self.shown)
            return
        _refuse_foreign_manifest(folder, self.flag, self.shown)
        manifest = _read_manifest(folder)
        ours = manifest is not None and bool(manifest.get("created_folder"))
        user = None if ours or self.force else _first_user_entry(folder, manifest)
        if user is not None:
            raise ValueError(
                f"{self.flag} {self.shown} is a non-empty folder that usblkit did not create "
                f"(it holds {user!r}); choose a new or empty folder, or add --force to write "
                "usblkit's files next to yours (none of yours is replaced or deleted)"
            )
        self._check_collisions(self.expected, manifest)
        for tree in self.trees:
            self._check_tree(tree, manifest)
        _probe_writable(folder, self.flag, self.shown)

    def _check_collisions(self, names: Iterable[str], manifest: dict[str, Any] | None) -> None:
        for rel in names:
            self._check_parents(rel, manifest)
            dest = self.folder / rel
            if dest.is_dir() and not dest.is_symlink():
                raise ValueError(
                    f"{self.flag} {self.shown}: {rel!r} is a folder where usblkit writes a file; "
                    "move it away or choose another folder"
                )
            if (dest.exists() or dest.is_symlink()) and not _owned(manifest, self.folder, rel):
                raise ValueError(
                    f"{self.flag} {self.shown}: {rel!r} exists and was not written by usblkit "
                    "(or was changed since); move it away or choose another folder"
                )

    def _check_parents(self, rel: str, manifest: dict[str, Any] | None) -> None:
        """Refuse ``a/b/file`` when ``a`` or ``a/b`` is a file or a link (usblkit would have to
        replace it by a folder, or write through the link out of ``--out``)."""
        parts = rel.split("/")[:-1]
        for i in range(1, len(parts) + 1):
            sub = "/".join(parts[:i])
            path = self.folder / sub
            if path.is_symlink() or (path.exists() and not path.is_dir()):
                what = "a link" if path.is_symlink() else "a file"
                raise ValueError(
                    f"{self.flag} {self.shown}: {sub!r} is {what} where usblkit writes the folder "
                    f"of {rel!r}; move it away or choose another folder"
                )

    def _check_tree(self, rel: str, manifest: dict[str, Any] | None) -> None:
        """Refuse a sub-folder usblkit owns whole (``claim_tree``) that it did not make."""
        path = self.folder / rel
        owned = manifest is not None and rel in manifest.get("trees", [])
        if not (path.exists() or path.is_symlink()):
            return
        if not owned:
            raise ValueError(
                f"{self.flag} {self.shown}: {rel!r} exists and was not made by usblkit; move it "
                "away or choose another folder"
            )
        if path.is_symlink() or not path.is_dir():
            raise ValueError(
                f"{self.flag} {self.shown}: {rel!r} is no longer the folder usblkit made; move "
                "it away or choose another folder"
            )

    def claim_tree(self, rel: str) -> Path:
        """Create ``folder/rel`` as a sub-folder owned whole by usblkit (sweep checkpoints)."""
        created = not self.folder.exists()
        if not created:
            _refuse_foreign_manifest(self.folder, self.flag, self.shown)
        manifest = None if created else _read_manifest(self.folder)
        self._check_tree(rel, manifest)
        path = self.folder / rel
        self._makedirs(self.folder)
        manifest = manifest or _new_manifest(created)
        if rel not in manifest["trees"]:
            manifest["trees"] = sorted({*manifest["trees"], rel})
            _write_manifest(self.folder, manifest)
        path.mkdir(exist_ok=True)
        return path

    def open_stream(self, rel: str) -> Any:
        """Create ``folder/rel`` (which must not exist) for appending as the run goes (a live
        recording), in a folder that :meth:`check` accepted; :meth:`adopt` lists it in the
        manifest when it is complete. A file left unlisted (the run was killed) is then the
        user's: never replaced, and the folder is refused for another recording."""
        path = self.folder / rel
        if path.exists() or path.is_symlink():
            raise ValueError(
                f"{self.flag} {self.shown} already holds {rel!r}; choose a new or empty folder"
            )
        created = not self.folder.exists()
        self._makedirs(self.folder)
        manifest = None if created else _read_manifest(self.folder)
        if manifest is None:
            _write_manifest(self.folder, _new_manifest(created))
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, public_mode())
        return os.fdopen(fd, "w", encoding="utf-8", buffering=1)

    def adopt(self, rel: str) -> None:
        """List the finished file ``folder/rel`` (written by :meth:`open_stream`) in the
        manifest as this command's."""
        path = self.folder / rel
        manifest = _read_manifest(self.folder) or _new_manifest(created=False)
        entry = {"bytes": path.stat().st_size, "sha256": _sha256(path), "command": self.command}
        with defer_sigint():
            manifest["files"][rel] = entry
            _write_manifest(self.folder, manifest)

    def _makedirs(self, path: Path) -> None:
        missing = [p for p in [path, *path.parents] if not p.exists()]
        for p in reversed(missing):
            p.mkdir()
            os.chmod(p, public_mode(directory=True))
            self._created_dirs.append(p)

    def _remove_created_dirs(self) -> None:
        for p in reversed(self._created_dirs):
            with contextlib.suppress(OSError):
                p.rmdir()
        self._created_dirs.clear()

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """Yield an empty staging folder; on success move its files into place.

        On any exception (Ctrl-C included) the staging folder is removed and the previous
        output is left exactly as it was.
        """
        self.check()
        existed = self.folder.is_dir()
        parent = self.folder if existed else self.folder.parent
        if not existed:
            self._makedirs(parent)
        tmp = Path(tempfile.mkdtemp(prefix=_STAGING, dir=parent))
        os.chmod(tmp, public_mode(directory=True))
        try:
            yield tmp
            self._commit(tmp, existed)
        except BaseException:
            with defer_sigint():
                shutil.rmtree(tmp, ignore_errors=True)
                if not self.folder.exists() or not any(self.folder.iterdir()):
                    self._remove_created_dirs()
            raise

    def _staged_files(self, tmp: Path) -> list[str]:
        names = []
        for root, _dirs, files in os.walk(tmp):
            rel_root = os.path.relpath(root, tmp)
            for name in files:
                rel = name if rel_root == "." else f"{rel_root}/{name}"
                names.append(rel.replace(os.sep, "/"))
        return sorted(names)

    def _commit(self, tmp: Path, existed: bool) -> None:
        _not_interrupted()
        names = self._staged_files(tmp)
        entries = {
            rel: {
                "bytes": (tmp / rel).stat().st_size,
                "sha256": _sha256(tmp / rel),
                "command": self.command,
            }
            for rel in names
        }
        if not existed:
            if self.folder.exists():  # someone made it meanwhile: merge file by file instead
                existed = True
            else:
                manifest = _new_manifest(created=True)
                manifest["files"] = entries
                _write_manifest(tmp, manifest)
                with defer_sigint() as got:
                    os.replace(tmp, self.folder)
                    _COMMITS[0] += 1
                self._created_dirs.clear()
                if got:
                    raise InterruptedAfterWrite
                return
        _refuse_foreign_manifest(self.folder, self.flag, self.shown)
        manifest = _read_manifest(self.folder) or _new_manifest(created=False)
        self._check_collisions(names, manifest)
        old = manifest["files"]
        stale = [
            rel
            for rel, e in old.items()
            if rel not in entries
            and isinstance(e, dict)
            and e.get("command") == self.command
            and _owned(manifest, self.folder, rel)
        ]
        with defer_sigint() as got:
            for rel in names:
                dest = self.folder / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / rel, dest)
            for rel in stale:
                (self.folder / rel).unlink(missing_ok=True)
                old.pop(rel, None)
            old.update(entries)
            manifest["version"] = _new_manifest(False)["version"]
            _write_manifest(self.folder, manifest)
            _COMMITS[0] += 1
            shutil.rmtree(tmp, ignore_errors=True)
        if got:
            raise InterruptedAfterWrite


#: Environment variable naming usblkit's state folder (the record of single files it wrote).
STATE_ENV = "USBLKIT_STATE_DIR"
_RECORD = "written-files.json"
#: Most entries the record keeps (the oldest are dropped; an unrecorded file is only refused).
_RECORD_MAX = 10_000


def state_dir() -> Path:
    """usblkit's own state folder: ``$USBLKIT_STATE_DIR``, else ``$XDG_STATE_HOME/usblkit``,
    else ``~/.local/state/usblkit`` (``%LOCALAPPDATA%\\usblkit`` on Windows)."""
    given = os.environ.get(STATE_ENV, "").strip()
    if given:
        return Path(given)
    base = os.environ.get("XDG_STATE_HOME", "").strip()
    if not base and os.name == "nt":
        base = os.environ.get("LOCALAPPDATA", "").strip()
    return (Path(base) if base else Path.home() / ".local" / "state") / "usblkit"


def _load_record() -> dict[str, Any]:
    """The files usblkit wrote by name (absolute path → size, SHA-256, command, time)."""
    try:
        data = json.loads((state_dir() / _RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not (isinstance(data, dict) and data.get("tool") == "usblkit"):
        return {}
    files = data.get("files")
    if not isinstance(files, dict):
        return {}
    return {k: e for k, e in files.items() if isinstance(k, str) and _valid_entry(e)}


@contextlib.contextmanager
def _record_lock() -> Iterator[None]:
    """Serialise the updates of the record between processes (``fcntl.flock`` where there is
    one; elsewhere a lost update only means a later refusal)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux
        yield
        return
    folder = state_dir()
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{_RECORD}.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _still_there(path: str, entry: dict[str, Any]) -> bool:
    try:
        return os.stat(path).st_size == entry.get("bytes")
    except OSError:
        return False


def _remember(path: Path, entry: dict[str, Any]) -> None:
    """Add ``path`` to the record (best effort: without it the file is refused next time)."""
    with contextlib.suppress(OSError):
        with _record_lock():
            files = _load_record()
            files[str(path)] = entry
            kept = sorted(
                ((k, e) for k, e in files.items() if _still_there(k, e)),
                key=lambda item: float(item[1].get("written", 0.0)),
            )[-_RECORD_MAX:]
            data = {"tool": "usblkit", "format": _FORMAT, "files": dict(kept)}
            folder = state_dir()
            with replacing(folder / _RECORD, prefix=f"{_RECORD}.", public=False) as tmp:
                text = json.dumps(data, indent=1, sort_keys=True) + "\n"
                Path(tmp).write_text(text, encoding="utf-8")


def _matches(path: Path, entry: object) -> bool:
    """Whether the regular file ``path`` still holds what ``entry`` recorded."""
    if not _valid_entry(entry):
        return False
    assert isinstance(entry, dict)
    try:
        return (
            not path.is_symlink()
            and path.is_file()
            and path.stat().st_size == entry["bytes"]
            and _sha256(path) == entry["sha256"]
        )
    except OSError:
        return False


def written_by_usblkit(path: Path) -> bool:
    """Whether usblkit wrote the single file ``path`` and it is unchanged since (the record of
    :func:`state_dir`, or the manifest of the usblkit folder it lies in)."""
    path = Path(os.path.abspath(path))
    if _matches(path, _load_record().get(str(path))):
        return True
    return _owned(_read_manifest(path.parent), path.parent, path.name)


@dataclass
class PlotTarget:
    """A single named output file (``link-budget --plot FILE``, ``plan --export FILE``).

    Nothing but the file appears in its folder: what usblkit wrote is recorded in
    :func:`state_dir` (a folder manifest that already lists the file is kept current).
    """

    path: Path
    flag: str = "--plot"
    command: str = "plot"  # recorded with the file

    @property
    def shown(self) -> str:
        return repr(str(self.path))

    def check(self) -> None:
        """Refuse an existing file usblkit did not write, or an unwritable folder."""
        folder = self.path.parent
        blocker = _first_file_ancestor(folder)
        if blocker is not None:
            raise ValueError(f"{self.flag} {self.shown}: {str(blocker)!r} is a file, not a folder")
        if self.path.name == MANIFEST:
            raise ValueError(f"{self.flag} {self.shown}: that name is usblkit's manifest's")
        if self.path.is_dir() and not self.path.is_symlink():
            raise ValueError(f"{self.flag} {self.shown} is a folder; give a file name")
        self._check_owned()
        _probe_writable(_nearest_existing(folder), self.flag, self.shown)

    def _check_owned(self) -> None:
        if (self.path.exists() or self.path.is_symlink()) and not written_by_usblkit(self.path):
            raise ValueError(
                f"{self.flag} {self.shown} exists and was not written by usblkit (or was changed "
                "since); remove it or choose another name"
            )

    def write(self, produce: Callable[[Path], object]) -> None:
        """``produce(path)`` writes the file at a staging path next to the target; then it is
        given the permissions of a plain ``open`` and moved into place (:meth:`commit`)."""
        missing = [p for p in self.path.parents if not p.exists()]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=_STAGING, suffix=self.path.suffix, dir=self.path.parent)
        os.close(fd)
        staged = Path(name)
        done = False
        try:
            produce(staged)
            os.chmod(staged, public_mode())
            self.commit(staged)
            done = True
        finally:
            staged.unlink(missing_ok=True)
            if not done:  # the folders this write made go again
                for p in missing:
                    with contextlib.suppress(OSError):
                        p.rmdir()

    def commit(self, staged: Path) -> None:
        """Move the finished file ``staged`` (in the same folder) into place and record it."""
        _not_interrupted()
        self._check_owned()  # again: the file may have appeared while the work ran
        folder = self.path.parent
        entry = {
            "bytes": staged.stat().st_size,
            "sha256": _sha256(staged),
            "command": self.command,
            "written": time.time(),
        }
        with defer_sigint() as got:
            os.replace(staged, self.path)
            _COMMITS[0] += 1
            _remember(self.path, entry)
            manifest = _read_manifest(folder)
            if manifest is not None and self.path.name in manifest["files"]:
                manifest["files"][self.path.name] = {
                    k: entry[k] for k in ("bytes", "sha256", "command")
                }
                _write_manifest(folder, manifest)
        if got:
            raise InterruptedAfterWrite


def prepare_output(
    out: Path | None,
    *,
    command: str,
    force: bool = False,
    expected: Iterable[str] = (),
    trees: Iterable[str] = (),
    flag: str = "--out",
) -> OutputTarget | None:
    """Check ``--out`` before any work; ``None`` when the command writes no files.

    ``expected``: every file (relative path) the command will write; ``trees``: the sub-folders
    it owns whole (:meth:`OutputTarget.claim_tree`). A clash with any of them is refused here.
    """
    if out is None:
        return None
    target = OutputTarget(
        Path(os.path.abspath(out)),
        command,
        force=force,
        flag=flag,
        expected=tuple(expected),
        trees=tuple(trees),
    )
    target.check()
    return target


def prepare_plot(path: Path | None) -> PlotTarget | None:
    """Check ``--plot FILE`` before any work."""
    if path is None:
        return None
    target = PlotTarget(Path(os.path.abspath(path)))
    target.check()
    return target
