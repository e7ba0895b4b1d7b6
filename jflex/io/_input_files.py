"""Input files read safely: a regular file only (a FIFO or a device would block or never end),
UTF-8 text, and every refusal one line naming the file."""

from __future__ import annotations

import os
import stat


def _why_not_regular(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "it is a folder, not a file"
    if stat.S_ISFIFO(mode):
        return "it is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "it is a device, not a regular file"
    return "it is not a regular file"


def read_text(path, where: str, encoding: str = "utf-8") -> str:
    """The text of the file ``path`` (``where`` names it in errors). Anything but a regular file
    is refused before it is opened, and it is opened non-blocking and checked again, so a FIFO
    swapped in meanwhile never blocks; a missing file, one that cannot be read and one that is
    not UTF-8 text are each one line."""
    try:
        why = _why_not_regular(os.stat(path).st_mode)
        if why is None:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
            with os.fdopen(fd, "rb") as fh:
                why = _why_not_regular(os.fstat(fh.fileno()).st_mode)
                data = b"" if why else fh.read()
    except OSError as e:
        raise ValueError(f"{where}: cannot be read: {e.strerror or e}") from None
    if why:
        raise ValueError(f"{where}: cannot be read: {why}")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as e:
        raise ValueError(f"{where}: cannot be read: not UTF-8 text (byte {e.start})") from None
