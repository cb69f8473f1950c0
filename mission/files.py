"""Files a run writes: replaced atomically, so a reader (or a killed run) never sees half of one."""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from typing import Any


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Read once, at import: setting the umask to read it is process-wide, so not while worker threads create files.
_UMASK = _read_umask()


def is_special(path: str) -> bool:
    """True for a path that names a device, a FIFO or a socket (``/dev/full``, ``/dev/stdout``): a stream to
    write into, never a file to replace (renaming over ``/dev/full`` as root would delete the device)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _mode_for(target: str) -> int:
    """The replaced file's permissions, or what ``open`` would give a new one."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return 0o666 & ~_UMASK


def write_json_atomic(path: str, payload: Any) -> None:
    """Write ``payload`` as JSON to a temporary file beside ``path``, fsync it, then rename it over ``path``.

    An existing file at ``path`` is only ever replaced by a complete one (through a symbolic link, the file it
    points at). A device or a FIFO is written into, not replaced. The new file gets the permissions a plain
    ``open`` would give it, or those of the file it replaces (mkstemp's are owner-only). Raises OSError (ENOSPC, EFBIG, EACCES...) with the
    temporary file removed.
    """
    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")


def write_text_atomic(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) as :func:`write_json_atomic` writes its JSON: whole or not at all."""
    if is_special(path):
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        return
    target = os.path.realpath(path)
    folder = os.path.dirname(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fchmod(fh.fileno(), _mode_for(target))
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
