"""Output paths given on the command line: checked before any work is done."""

from __future__ import annotations

import tempfile
from pathlib import Path

from .errors import UsageError

__all__ = ["check_writable"]


def check_writable(path: Path | str | None, flag: str, is_dir: bool = True) -> None:
    """Raise UsageError unless ``path`` (a folder, or a file's folder) can be created/written."""
    if path is None:
        return
    path = Path(path)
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
