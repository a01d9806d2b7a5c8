"""Files and folders: output paths checked before any work, atomic writes, the cache.

Everything twin writes goes through :func:`atomic_write_text` (or the same
write-then-rename pattern), so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import UsageError

__all__ = ["check_writable", "atomic_write_text", "cache_dir"]


def check_writable(path: Path | str | None, flag: str, is_dir: bool = True) -> None:
    """Raise UsageError unless ``path`` (a folder, or a file's folder) can be created/written."""
    if path is None:
        return
    path = Path(path)
    if is_dir and path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {path}: is a file, not a folder (choose a folder)")
    if not is_dir and path.is_dir():
        raise UsageError(f"{flag} {path}: is a folder, not a file (give a file name)")
    probe = path if is_dir else path.parent
    while not probe.exists():
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise OSError
        # os.access says yes to root everywhere; only a real file says whether it works
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError:
        raise UsageError(f"{flag} {path}: cannot write there (choose a writable folder)") from None


def atomic_write_text(path: Path | str, text: str) -> None:
    """Write ``text`` to a temporary name beside ``path``, then rename it into place.

    The temporary name carries the process id, so parallel workers writing the same
    cache entry never interleave.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)      # never leave the temporary behind
        raise


def cache_dir() -> Path:
    """Where identified models and calibrations are kept between runs.

    ``$TWIN_CACHE`` when set (tests and CI point it at a scratch folder), else
    ``~/.cache/twin``.
    """
    return Path(os.environ.get("TWIN_CACHE") or Path.home() / ".cache" / "twin")
