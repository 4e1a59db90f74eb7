"""Atomic output: a failed run leaves no half-written file; one writer per output folder."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and rename it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
            os.replace(tmp, path)
        except OSError as exc:          # e.g. a full disk: the error names the file the user asked for
            if exc.filename is None or str(exc.filename) == tmp:
                raise OSError(exc.errno, exc.strerror, str(path)) from exc
            raise
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def atomic_savefig(fig, path, **kwargs) -> None:
    """Save a matplotlib figure atomically (format from the suffix)."""
    import io

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", **kwargs)
    atomic_write_bytes(path, buf.getvalue())


def atomic_savez(path, **arrays) -> None:
    import io

    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def atomic_savemat(path, arrays: dict) -> None:
    """A MATLAB .mat file (``scipy.io.savemat``, version 5, compressed), written whole or not at all."""
    import io

    from scipy.io import savemat

    buf = io.BytesIO()
    savemat(buf, arrays, do_compression=True, oned_as="column")
    atomic_write_bytes(path, buf.getvalue())


def to_jsonable(obj):
    """Convert numpy scalars/arrays (recursively) into plain Python; non-finite floats become None."""
    import math

    from collections.abc import Mapping

    import numpy as np

    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _exchange(a, b) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    import ctypes
    import errno

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _carry_over(old: Path, stage: Path) -> None:
    """Hard-link into ``stage`` what ``old`` holds and the new set does not write (a user's files)."""
    import shutil

    try:
        entries = list(old.iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return
    for e in entries:
        dst = stage / e.name
        if dst.exists() or dst.is_symlink():
            continue
        try:
            if e.is_dir() and not e.is_symlink():
                shutil.copytree(e, dst, symlinks=True, copy_function=os.link)
            elif e.is_symlink():
                os.symlink(os.readlink(e), dst)
            else:
                os.link(e, dst, follow_symlinks=False)
        except FileNotFoundError:          # a concurrent writer moved it away: nothing to keep
            pass
        except OSError:                    # no hard links here: copy instead
            if e.is_dir():
                shutil.copytree(e, dst, symlinks=True, dirs_exist_ok=True)
            else:
                shutil.copy2(e, dst)


def _swappable(path: Path) -> bool:
    """A folder is swapped whole unless it holds subfolders, is a mount point or holds the current
    folder (e.g. ``--out .`` or ``--out ~``): such a folder is the user's, and gets each file replaced."""
    if os.path.ismount(path):
        return False
    cwd = os.path.realpath(os.getcwd())
    if cwd == str(path) or cwd.startswith(str(path) + os.sep):
        return False
    try:
        return not any(e.is_dir(follow_symlinks=False) for e in os.scandir(path))
    except FileNotFoundError:
        return True


class atomic_dir:
    """Build a folder's files in a temporary sibling and swap the whole folder in on success.

    ``with atomic_dir(out) as tmp: write files into tmp``. On an exception the temporary folder is
    removed and ``out`` is left as it was. On success the staged folder replaces ``out`` in one step:
    a new ``out`` appears with one rename; an existing one is exchanged with the stage atomically
    (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere the old folder is renamed aside and the new one
    renamed in) and the old one removed. Files of the old folder that the new set does not write
    (a user's files in a folder passed as ``--out``) are hard-linked into the stage first, so they are
    kept. Readers and concurrent writers see either the old complete set or one new complete set,
    never a mix: with two writers the last to swap wins, and neither fails (the command line takes
    :class:`out_lock` first, so that a second run refuses instead). A folder that holds
    subfolders, is a mount point or holds the current folder is not swapped: each file is replaced in
    it by one ``os.replace`` (whole files, but concurrent writers may mix there).
    """

    def __init__(self, path):
        self.path = Path(os.path.realpath(path))

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        import shutil

        try:
            if exc_type is None:
                self._commit()
        finally:
            shutil.rmtree(self.tmp, ignore_errors=True)
        if isinstance(exc, OSError) and exc.filename is not None:
            name = os.fspath(exc.filename)
            if isinstance(name, str) and name.startswith(str(self.tmp) + os.sep):
                # a file that failed in the stage (a full disk) is named as the user asked for it
                raise OSError(exc.errno, exc.strerror, str(self.path) + name[len(str(self.tmp)):]) from exc
        return False

    def _commit(self) -> None:
        import errno
        import shutil
        import stat

        os.chmod(self.tmp, 0o777 & ~_UMASK)
        for _ in range(100):                       # each retry means another writer swapped meanwhile
            if not os.path.lexists(self.path):
                try:
                    os.rename(self.tmp, self.path)
                    return
                except OSError as e:               # created by another writer meanwhile
                    if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                        raise
                    continue
            try:
                mode = os.lstat(self.path).st_mode
            except FileNotFoundError:               # moved aside by another writer since lexists
                continue
            if not stat.S_ISDIR(mode):
                raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(self.path))
            if not _swappable(self.path):
                for f in sorted(self.tmp.iterdir()):
                    os.replace(f, self.path / f.name)
                return
            _carry_over(self.path, self.tmp)
            try:
                os.chmod(self.tmp, self.path.stat().st_mode & 0o7777)
            except FileNotFoundError:
                continue
            if _exchange(self.tmp, self.path):     # self.tmp now holds the old folder: removed below
                return
            aside = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.old.", dir=self.path.parent))
            try:
                os.rename(self.path, aside / "d")
            except FileNotFoundError:              # another writer moved it aside first
                shutil.rmtree(aside, ignore_errors=True)
                continue
            try:
                os.rename(self.tmp, self.path)
                return
            except OSError as e:
                if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
            finally:
                shutil.rmtree(aside, ignore_errors=True)
        raise OSError(errno.EBUSY, "too many concurrent writers", str(self.path))


def _pid_in(fd) -> int | None:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 64).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def _alive(pid) -> bool:
    if pid is None:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:         # another user's live process
        return True
    return True


class out_lock:
    """``with out_lock(out):`` this process is the only avc run writing the folder ``out``.

    The lock is the file ``.NAME.lock`` beside ``out`` (in its parent), made with O_CREAT|O_EXCL and
    holding the writer's process id; the writer also holds an flock on it, which the system drops when
    the process ends however it ends. A second run finds the file: while its flock is held it refuses
    with an InputError giving the other's process id; a file left by a run that died (no flock) is
    taken over. The file is removed on leaving. Where the file system has no flock, a file whose
    process id is no live process is taken over instead."""

    GRACE_S = 2.0          # a lock file still empty after this long belongs to a run that died

    def __init__(self, path, what: str = "--out"):
        self.path = Path(os.path.realpath(path))
        self.lock = self.path.parent / f".{self.path.name}.lock"
        self.what = what
        self.fd = None

    def __enter__(self):
        import fcntl
        import time

        from avc.errors import InputError

        self.path.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        while True:
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_RDWR, 0o644)
            except FileExistsError:
                fd = None
            if fd is not None:                                 # ours: flock, then the pid
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX)             # (a looker holds it a moment at most)
                except OSError:                                # no flock here: the pid alone
                    pass
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd = fd
                return self
            try:
                fd = os.open(self.lock, os.O_RDWR)
            except FileNotFoundError:                          # released meanwhile: try again
                continue
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    held = False
                except BlockingIOError:                        # a live run holds it
                    held = True
                except OSError:                                # no flock here: is its process alive?
                    held = _alive(_pid_in(fd))
                if held:
                    pid = _pid_in(fd)
                    raise InputError(f"{self.what} {self.path}: another avc run (process "
                                     f"{'unknown' if pid is None else pid}) is writing this folder; wait for it "
                                     f"to finish or give another folder (lock file {self.lock})",
                                     parameter="out") from None
                try:
                    same = os.stat(self.lock).st_ino == os.fstat(fd).st_ino
                except FileNotFoundError:
                    same = False
                if not same:                                   # released and replaced meanwhile
                    continue
                pid = _pid_in(fd)
                if pid is None and time.monotonic() - t0 < self.GRACE_S:
                    os.close(fd)                               # a run between its O_EXCL and its flock
                    fd = None
                    time.sleep(0.01)
                    continue
                # no flock: the run that made it has ended (its pid, if any, is stale): take it over
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd, fd = fd, None
                return self
            finally:
                if fd is not None:
                    os.close(fd)

    def __exit__(self, *exc):
        try:
            os.unlink(self.lock)          # before the flock goes, so no one takes over a removed file
        except FileNotFoundError:
            pass
        finally:
            os.close(self.fd)
            self.fd = None
        return False


def load_path_model(path) -> np.ndarray:
    """A secondary-path model measured elsewhere, as ``avc.fxlms``' ``model`` takes it.

    * ``.csv``: the impulse response [error unit per actuator unit, one value per sample, from the
      command's sample on]: one column for one path, or one column per (sensor, actuator) path in
      row-major order (sensor 0 actuator 0, sensor 0 actuator 1, ...); lines starting with ``#`` are
      comments. Returns (M,) or (M, paths).
    * ``.mat``: a variable ``impulse_response`` of shape (M,) or (K, J, M), or ``frf`` (complex, the
      per-line gains (K, J, H) or (H,)).
    A missing file, another suffix or another layout raises InputError naming ``model_file``.
    """
    from avc.errors import InputError

    p = Path(path)
    if not p.is_file():
        raise InputError(f"model_file: {p}: no such file", parameter="model_file")
    if p.suffix.lower() == ".csv":
        try:
            arr = np.loadtxt(p, delimiter=",", comments="#", ndmin=1, dtype=float)
        except ValueError as exc:
            raise InputError(f"model_file: {p}: not a table of numbers ({str(exc).splitlines()[0]})",
                             parameter="model_file") from None
        if arr.size == 0 or arr.ndim > 2 or not np.all(np.isfinite(arr)):
            raise InputError(f"model_file: {p}: expected finite impulse-response samples, one column per path",
                             parameter="model_file")
        return arr
    if p.suffix.lower() == ".mat":
        from scipy.io import loadmat

        try:
            data = loadmat(p, squeeze_me=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"model_file: {p}: not a MATLAB file ({exc})", parameter="model_file") from None
        for name in ("impulse_response", "frf"):
            if name in data:
                arr = np.asarray(data[name])
                arr = arr.ravel() if min(arr.shape) == 1 and arr.ndim == 2 else arr
                if arr.size and np.all(np.isfinite(arr)):
                    return arr if name == "frf" else arr.real.astype(float)
        raise InputError(f"model_file: {p}: expected a variable impulse_response (M,) or (K, J, M), or frf",
                         parameter="model_file")
    raise InputError(f"model_file: {p}: expected a .csv or .mat file", parameter="model_file")
