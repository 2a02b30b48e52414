"""Reading a file someone else supplied, without trusting its size (a vehicle file, a
flight log, a recording to replay): never more than a limit, never blocked by a FIFO."""
from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["TooLarge", "read_bounded"]


class TooLarge(Exception):
    """The file holds more than the limit; ``size`` when its size was known up front."""

    def __init__(self, size: int | None = None):
        super().__init__(size)
        self.size = size


def read_bounded(path: str | Path, limit: int, *, head: bytes = b"", chunk: int = 1 << 20) -> bytes:
    """At most ``limit`` bytes of the file, else TooLarge: a regular file's size is checked
    first, a device (/dev/zero) is read no further than the limit. ``head``: when the file
    does not open with these bytes, what it opens with is returned at once (the caller
    says it is not the kind of file it reads). O_NONBLOCK for the open only, so that a
    FIFO without a writer does not block it. OSError as the system gives it."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        os.set_blocking(fd, True)
        st = os.fstat(fd)
        if stat.S_ISREG(st.st_mode) and st.st_size > limit:
            raise TooLarge(st.st_size)
        chunks: list[bytes] = []
        n = 0
        if head:
            first = os.read(fd, len(head))
            if first != head:
                return first
            chunks.append(first)
            n = len(first)
        while n <= limit:
            data = os.read(fd, min(chunk, limit + 1 - n))
            if not data:
                break
            chunks.append(data)
            n += len(data)
    finally:
        os.close(fd)
    if n > limit:
        raise TooLarge()
    return b"".join(chunks)
