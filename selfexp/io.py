"""Atomic file writes and pickle-free loading shared by every app; a full disk at any write is one DiskFull."""

from __future__ import annotations

import errno
import json
import os
import secrets
import shutil
import stat
from collections.abc import Collection, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import torch

# what a full disk or an exhausted quota looks like: OSError's errno, or the text of a library's own error type
# (safetensors raises SafetensorError "... I/O error: No space left on device (os error 28)", not OSError)
_DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
_DISK_FULL_TEXTS = (
    *(f"(os error {n})" for n in _DISK_FULL_ERRNOS),
    *(os.strerror(n) for n in _DISK_FULL_ERRNOS),
)


def size_text(n: float) -> str:
    """A byte count for a message: `512 B`, `0.6 MiB`, `14.0 TiB`."""
    if n < 1024:
        return f"{int(n)} B"
    for unit in ("KiB", "MiB", "GiB", "TiB"):
        n /= 1024
        if n < 1024 or unit == "TiB":
            return f"{n:.1f} {unit}"
    raise AssertionError("unreachable")


def free_bytes(path: str | os.PathLike) -> int | None:
    """Free space of the file system holding `path` (or its nearest existing parent); None when unknown."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def is_disk_full(exc: BaseException | None) -> bool:
    """Whether `exc` (or an error it was raised from) says the disk or the user's quota is full."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in _DISK_FULL_ERRNOS:
            return True
        if any(text in str(exc) for text in _DISK_FULL_TEXTS):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


class DiskFull(OSError):
    """A write that found no space left: one line naming the file, the space it needed and the space free."""

    def __init__(self, path: str | os.PathLike, need: int | None = None, what: str = "writing it"):
        self.path, self.need = Path(path), need
        free = free_bytes(path)
        needs = f"it needs about {size_text(need)}, " if need is not None else ""
        frees = f"{size_text(free)} free" if free is not None else "free space unknown"
        super().__init__(errno.ENOSPC, f"{path}: disk full while {what} ({needs}{frees})", str(path))

    def __str__(self) -> str:
        return str(self.strerror)


@contextmanager
def disk_full_as_one_line(path: str | os.PathLike, need: int | None = None, what: str = "writing it"):
    """Turn a full disk met inside the block (any library's error type) into DiskFull naming `path`."""
    try:
        yield
    except DiskFull:
        raise
    except BaseException as exc:
        if is_disk_full(exc):
            raise DiskFull(path, need, what) from None
        raise


def require_space(path: str | os.PathLike, need: int, what: str) -> None:
    """DiskFull unless `need` bytes are free where `path` is: for writers that would fail silently (W&B)."""
    free = free_bytes(path)
    if free is not None and free < need:
        raise DiskFull(path, need, what)


def append_line(path: str | os.PathLike, line: str) -> None:
    """Append one line to a log file; a full disk leaves the file as it was (no torn line) and raises DiskFull."""
    data = (line.rstrip("\n") + "\n").encode()
    with disk_full_as_one_line(path, len(data)):
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            size = os.fstat(fd).st_size
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            except BaseException:
                os.ftruncate(fd, size)  # (truncating never needs space)
                raise
        finally:
            os.close(fd)


def existing_entries(root: str | os.PathLike) -> set[Path]:
    """Every file and folder under `root`, `root` included: what a command found before it wrote anything."""
    root = Path(root)
    if not root.exists():
        return set()
    return {root, *root.rglob("*")}


def remove_new_entries(
    root: str | os.PathLike, before: set[Path], files: Collection[str] | None = None
) -> None:
    """Remove what was created under `root` (itself included) since `existing_entries` gave `before`: the new
    files (only those named in `files`, when given) and the new folders left empty; never what was there then."""
    root = Path(root)
    for p in sorted(existing_entries(root) - before, key=lambda q: len(q.parts), reverse=True):
        try:
            if p.is_dir() and not p.is_symlink():
                p.rmdir()  # only ever removes an empty folder
            elif files is None or p.name in files:
                p.unlink()
        except OSError:
            pass  # a folder that holds something else is left as it is


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _hidden_sibling(path: Path, suffix: str, create) -> Path:
    """Create a new hidden entry `.{name}.{random}{suffix}` beside `path` with `create(candidate)`."""
    for _ in range(100):
        candidate = path.with_name(f".{path.name}.{secrets.token_hex(4)}{suffix}")
        try:
            create(candidate)
        except FileExistsError:
            continue
        return candidate
    raise FileExistsError(f"{path.parent}: could not create a temporary entry for {path.name}")


def temp_file_beside(path: Path, suffix: str = ".tmp") -> Path:
    """A new empty hidden file beside `path`. Unlike tempfile.mkstemp (mode 0600), its mode follows the
    umask, as any file the user writes, so a published checkpoint is as readable as its folder."""
    return _hidden_sibling(
        path, suffix, lambda p: os.close(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    )


def temp_dir_beside(path: Path) -> Path:
    """A new empty hidden folder beside `path`, its mode following the umask (tempfile.mkdtemp gives 0700)."""
    return _hidden_sibling(path, "", lambda p: os.mkdir(p, 0o777))


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp", need: int | None = None) -> Iterator[Path]:
    """A temporary path beside `path`: renamed onto `path` when the block succeeds, removed when it fails; a full
    disk raises DiskFull naming `path` and `need`, the bytes it takes."""
    path = Path(path)
    with disk_full_as_one_line(path, need):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temp_file_beside(path, suffix)
        mode = stat.S_IMODE(tmp.stat().st_mode)
        try:
            yield tmp
            # writers that replace the file (safetensors' save_file makes its own, mode 0600) get the umask's mode
            if tmp.exists() and stat.S_IMODE(tmp.stat().st_mode) != mode:
                os.chmod(tmp, mode)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` through a temporary file and a rename, so readers never see half a file."""
    with atomic_path(path, need=len(data)) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write JSON atomically (sorted keys off, indented, trailing newline)."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, default=_json_default) + "\n").encode())


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, naming the file in the error when it is missing or corrupt."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: file not found") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: corrupt JSON ({exc})") from None


def save_tensors(path: str | os.PathLike, tensors: Mapping[str, torch.Tensor]) -> None:
    """Save a flat dict of tensors as safetensors, atomically."""
    need = sum(t.numel() * t.element_size() for t in tensors.values())
    with atomic_path(path, need=need) as tmp:
        from safetensors.torch import (
            save_file,
        )  # PyTorch loads with the first checkpoint, not with selfexp.io

        save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(tmp))


def load_tensors(path: str | os.PathLike) -> dict[str, torch.Tensor]:
    """Load a safetensors file (no pickle), with a clear error for a missing or corrupt file."""
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint file not found")
    try:
        return load_file(str(path))
    except Exception as exc:  # safetensors raises its own SafetensorError
        raise ValueError(f"{path}: corrupt checkpoint ({exc})") from None


def save_npz(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    """Save arrays as an uncompressed .npz atomically (plain arrays only, loadable without pickle)."""
    need = sum(np.asarray(a).nbytes for a in arrays.values())
    with atomic_path(path, suffix=".npz", need=need) as tmp:
        np.savez(tmp, **arrays)


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load an .npz with allow_pickle=False, naming the file on failure."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:
        raise ValueError(f"{path}: corrupt or unreadable array file ({exc})") from None


def atomic_publish_dir(tmp_dir: Path, final_dir: Path) -> None:
    """Move a fully written temporary directory into place; an existing target is replaced."""
    final_dir.parent.mkdir(parents=True, exist_ok=True)
    if final_dir.exists():
        trash = final_dir.with_name(f".{final_dir.name}.old")
        shutil.rmtree(trash, ignore_errors=True)
        os.replace(final_dir, trash)
        os.replace(tmp_dir, final_dir)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(tmp_dir, final_dir)
    _fsync_dir(final_dir.parent)
