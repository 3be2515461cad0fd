"""Files that appear whole or not at all, and JSON that numpy values survive.

Importable from every layer (it depends on the standard library and numpy only): the one
JSON conversion (:func:`jsonable`), the one atomic writer (:func:`atomic`, used by
:func:`write_json` and the Parquet writers) and the result-folder staging of every run.

A run writes into a hidden staging folder next to its target and renames it into place when
everything is written (:class:`Staging`), so an interrupted or failed run leaves nothing at the
target. The staging folder's name holds its owner (host and process id): one that a killed
process left behind (SIGKILL, a crash) is removed by the next run to the same target, never
one of a process that is still alive. :func:`check_target` says, before anything runs, whether
the target can be written.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np


class OutputError(ValueError):
    """The output folder cannot be used (exists, is not writable, ...)."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def symlink_loop(path: str | os.PathLike[str]) -> Path | None:
    """The first component of ``path`` that is a symbolic link loop (``ln -s a a``), or None."""
    p = Path(path).expanduser().absolute()
    for q in (*reversed(p.parents), p):
        if not q.is_symlink():
            continue
        try:
            os.stat(q)
        except OSError as e:
            if e.errno == errno.ELOOP:
                return q
    return None


def check_target(target: str | os.PathLike[str]) -> Path:
    """Check that a result folder can be created at ``target``; return it as an absolute path.

    Raises:
        OutputError: ``target`` exists and is not an empty folder, is (or lies under) a
            symbolic link loop, or the nearest existing folder above it is not a writable
            folder.
    """
    t = Path(target).expanduser().absolute()
    loop = symlink_loop(t)
    if loop is not None:
        raise OutputError(
            f"output {str(t)!r}: {str(loop)!r} is a symbolic link loop (it points back to "
            "itself); remove the link or choose another --out"
        )
    if t.exists() or t.is_symlink():
        if not t.is_dir():
            raise OutputError(f"output {str(t)!r} exists and is not a folder")
        if any(t.iterdir()):
            raise OutputError(
                f"output folder {str(t)!r} already exists and is not empty; choose another --out "
                "or remove it"
            )
    anc = _existing_ancestor(t.parent)
    if not anc.is_dir():
        raise OutputError(f"cannot create {str(t)!r}: {str(anc)!r} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(f"cannot create {str(t)!r}: folder {str(anc)!r} is not writable")
    return t


def _host() -> str:
    """This machine's name as it appears in a staging folder's name (no dots)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:24] or "host"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (on this machine); unsure counts as alive."""
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError, OverflowError):
        return True
    return True


def stale_stagings(target: str | os.PathLike[str]) -> list[Path]:
    """The staging folders of ``target`` whose owner process (on this machine) is gone.

    Only names that :class:`Staging` makes (``.NAME.HOST-PID.XXXXXXXX``) count: a folder of
    another host, of a live process or of any other name is never listed.
    """
    t = Path(target).expanduser().absolute()
    head, host = f".{t.name}.", _host()
    own = re.compile(rf"{re.escape(host)}-(\d+)\.[^.]+")
    try:
        entries = list(t.parent.iterdir())
    except OSError:
        return []
    stale = []
    for p in entries:
        if not p.name.startswith(head):
            continue
        m = own.fullmatch(p.name[len(head) :])
        if m and p.is_dir() and not p.is_symlink() and not _alive(int(m.group(1))):
            stale.append(p)
    return sorted(stale)


class Staging:
    """A staging folder next to ``target``, renamed to ``target`` by :meth:`commit`.

    Use as a context manager: on leaving without a commit (an error, an interrupt) the staging
    folder and any parent folders it had to create are removed. Entering it first removes the
    staging folders of ``target`` left by dead processes (:func:`stale_stagings`).

    Example:
        >>> staging = Staging("runs/x")              # doctest: +SKIP
        >>> with staging as tmp:                      # doctest: +SKIP
        ...     (tmp / "a.json").write_text("{}")
        ...     final = staging.commit()
    """

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = check_target(target)
        self.path: Path | None = None
        self._created: list[Path] = []
        self._committed = False

    def __enter__(self) -> Path:
        parent = self.target.parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        for old in stale_stagings(self.target):
            shutil.rmtree(old, ignore_errors=True)
        owner = f"{_host()}-{os.getpid()}"
        try:
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
            prefix = f".{self.target.name}.{owner}."
            self.path = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
            self.path.chmod(0o777 & ~_umask())  # mkdtemp makes it private (0700)
        except OSError as e:
            self._cleanup()
            raise OutputError(f"cannot write to {str(parent)!r}: {e.strerror or e}") from e
        return self.path

    def commit(self) -> Path:
        """Rename the staging folder to the target (atomic on one filesystem)."""
        if self.path is None:
            raise RuntimeError("Staging.commit() outside of its with-block")
        if self.target.is_dir() and not any(self.target.iterdir()):
            self.target.rmdir()
        os.replace(self.path, self.target)
        self._committed = True
        return self.target

    def _cleanup(self) -> None:
        if self.path is not None and self.path.exists():
            shutil.rmtree(self.path, ignore_errors=True)
        for d in reversed(self._created):
            with contextlib.suppress(OSError):
                d.rmdir()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self._committed:
            self._cleanup()


def jsonable(x: Any) -> Any:
    """``x`` as JSON values: numpy scalars/arrays as Python values, paths as strings.

    Non-finite floats become the strings ``"inf"``, ``"-inf"`` and ``"nan"`` (strict JSON has
    no such numbers; ``float()`` reads the strings back), everywhere: config.json, run.json
    and the command's ``--json`` output. Anything else unknown becomes its ``repr``.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, Path):
        return str(x)
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return repr(x)


@contextlib.contextmanager
def atomic(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary name beside ``path``; rename it to ``path`` if the block succeeds.

    Example:
        >>> with atomic("out/table.parquet") as tmp:   # doctest: +SKIP
        ...     pq.write_table(table, tmp)
    """
    final = Path(path)
    tmp = final.with_name(f".{final.name}.partial")
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` (through :func:`jsonable`) as indented JSON, atomically."""
    text = json.dumps(jsonable(obj), indent=2, sort_keys=False, allow_nan=False) + "\n"
    with atomic(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def default_out(label: str, root: str | os.PathLike[str] = "runs") -> Path:
    """A new folder name for a run: ``ROOT/LABEL-YYYYmmdd-HHMMSS`` (``-1``, ``-2``… appended
    while that name exists). ``label`` is a scenario's name, or a file's stem; ``:`` becomes
    ``-`` (``file.py:NAME``)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{label.replace(':', '-')}-{stamp}"
    out, i = base, 1
    while out.exists():
        out, i = Path(f"{base}-{i}"), i + 1
    return out
