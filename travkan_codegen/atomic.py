"""Write outputs all-or-nothing, so a failed command never leaves a half-written output.

A verb checks every output path before its work (``check_output``: not empty, not a symbolic
link, the right kind, somewhere it can write) and writes all its files into temporaries beside
them (``staged``): files, folders whose files are added to an existing folder (``into``), or
folders replaced as a whole (``whole``). Only when the verb's work succeeded are they moved into
place; on any error the temporaries are removed and the targets are untouched. A folder is
replaced as a whole only if it is absent, empty or an earlier output of the same verb (its marker
file); anything else is refused, so a typo cannot delete a user's data.

A temporary's name holds its process id (``.NAME.tkstage<pid>-...``): a verb killed before it could
remove its temporaries (kill -9) leaves them behind, and the next verb that stages the same target
removes those whose process is gone.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from .errors import InputError

KINDS = ("file", "into", "whole")
STAGE_TAG = ".tkstage"


def _stage_prefix(name: str, what: str = "") -> str:
    return f".{name}{STAGE_TAG}{os.getpid()}-{what}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(folder: Path, name: str) -> None:
    """Remove the temporaries of target ``name`` in ``folder`` that a killed process left (its pid is gone)."""
    pattern = re.compile(rf"\.{re.escape(name)}{re.escape(STAGE_TAG)}(\d+)-")
    try:
        entries = list(folder.iterdir())
    except OSError:
        return
    for entry in entries:
        m = pattern.match(entry.name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    entry.unlink()


def _why(exc: OSError) -> str:
    return exc.strerror or exc.__class__.__name__


def _existing_ancestor(path: Path) -> Path:
    """The nearest existing folder at or above ``path``'s parent (where temporaries go)."""
    anc = path.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    return anc


def check_output(path: str | os.PathLike, arg: str, kind: str = "file", marker: str | None = None,
                 what: str = "an earlier output of this command") -> Path:
    """``path`` as a Path if a verb can write its ``kind`` of output there, else one InputError.

    Checked before the work: an empty path, a symbolic link, a folder where a file is expected
    (or the reverse), a file on the way, a place where nothing can be created (probed with a
    temporary file), and for ``whole`` a non-empty folder without ``marker``.
    """
    if str(path) == "":
        raise InputError(f"{arg} '': an empty path")
    p = Path(path)
    where = f"{arg} {p}"
    if p.is_symlink():
        raise InputError(f"{where}: is a symbolic link (outputs are not written through links)")
    if kind == "file" and p.is_dir():
        raise InputError(f"{where}: is a folder, expected a file")
    if kind != "file" and p.exists() and not p.is_dir():
        raise InputError(f"{where}: exists and is not a folder")
    if kind == "whole" and p.is_dir() and any(p.iterdir()) and not (marker and (p / marker).is_file()):
        raise InputError(f"{where}: a non-empty folder, not {what} (no {marker}); it would be replaced as a "
                         "whole, so give a new or empty folder")
    anc = _existing_ancestor(p)
    if not anc.is_dir():
        raise InputError(f"{where}: {anc} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=anc):
            pass
    except OSError as exc:
        raise InputError(f"{where}: cannot write in {anc} ({_why(exc)})") from None
    return p


@dataclass
class _Entry:
    kind: str
    target: Path
    tmp: Path
    arg: str


@dataclass
class Staging:
    """Temporaries of one verb's outputs; ``staged`` moves them into place or removes them."""

    entries: list[_Entry] = field(default_factory=list)

    def _add(self, kind: str, target: str | os.PathLike, arg: str) -> Path:
        target = Path(target)
        anc = _existing_ancestor(target)
        remove_stale_temporaries(anc, target.name)
        try:
            if kind == "file":
                fd, tmp = tempfile.mkstemp(prefix=_stage_prefix(target.name), suffix=target.suffix or ".tmp", dir=anc)
                os.close(fd)
            else:
                tmp = tempfile.mkdtemp(prefix=_stage_prefix(target.name), dir=anc)
        except OSError as exc:
            raise InputError(f"{arg} {target}: cannot write in {anc} ({_why(exc)})") from None
        self.entries.append(_Entry(kind, target, Path(tmp), arg))
        return Path(tmp)

    def file(self, target: str | os.PathLike, arg: str = "output") -> Path:
        """A temporary file that becomes ``target``."""
        return self._add("file", target, arg)

    def into(self, folder: str | os.PathLike, arg: str = "output") -> Path:
        """A temporary folder whose files are moved into ``folder`` (other files there stay)."""
        return self._add("into", folder, arg)

    def whole(self, folder: str | os.PathLike, arg: str = "output") -> Path:
        """A temporary folder that replaces ``folder`` as a whole (check it with ``check_output``)."""
        return self._add("whole", folder, arg)

    def _moves(self) -> list[tuple[Path, Path, _Entry]]:
        """(temporary, destination) of every move, each destination checked before anything moves."""
        moves = []
        for e in self.entries:
            if e.kind == "into":
                pairs = [(f, e.target / f.name) for f in sorted(e.tmp.iterdir())]
            else:
                pairs = [(e.tmp, e.target)]
            for src, dst in pairs:
                if dst.is_symlink() or (dst.is_dir() and (e.kind != "whole")):
                    raise InputError(f"{e.arg} {dst}: is a {'symbolic link' if dst.is_symlink() else 'folder'}, "
                                     "not replaced")
                moves.append((src, dst, e))
        return moves

    def commit(self) -> None:
        umask = os.umask(0)
        os.umask(umask)
        for src, dst, e in self._moves():
            try:
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.chmod(src, (0o777 if src.is_dir() else 0o666) & ~umask)  # mkstemp/mkdtemp made it private
                if e.kind == "whole" and dst.exists():
                    old = Path(tempfile.mkdtemp(prefix=_stage_prefix(dst.name, "old-"), dir=dst.parent))
                    os.replace(dst, old / dst.name)
                    os.replace(src, dst)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(src, dst)
            except OSError as exc:
                raise InputError(f"{e.arg} {dst}: cannot write ({_why(exc)})") from None

    def blame(self, exc: OSError) -> str:
        """One line for an OSError of the block: the output whose temporary it names, else the
        file it names (an input that could not be read), else the output written last."""
        name = Path(os.fsdecode(exc.filename)) if exc.filename is not None else None
        for e in reversed(self.entries):
            if name is None or name == e.tmp or e.tmp in name.parents:
                return f"{e.arg} {e.target}: cannot write ({_why(exc)})"
        return f"{name}: {_why(exc)}" if name is not None else f"output: cannot write ({_why(exc)})"

    def discard(self) -> None:
        for e in self.entries:
            if e.tmp.is_dir():
                shutil.rmtree(e.tmp, ignore_errors=True)
            elif e.tmp.exists():
                e.tmp.unlink()


@contextlib.contextmanager
def staged() -> Iterator[Staging]:
    """Outputs written into temporaries, moved into place when the block succeeds, else removed.
    An OSError in the block is one InputError naming the output (or the input) it concerns."""
    staging = Staging()
    try:
        try:
            yield staging
        except OSError as exc:
            raise InputError(staging.blame(exc)) from None
        staging.commit()
    finally:
        staging.discard()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` only on success."""
    with staged() as s:
        yield s.file(path)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))
