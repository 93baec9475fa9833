"""Keep PyBullet's C-level banners off stdout.

PyBullet's C code prints ``argv[0]=`` with ``printf`` when a client connects (and more when a
plugin loads). Python cannot silence that, and on stdout it corrupts what ``explore plugins
--format json`` and other machine-read output write there, so file descriptor 1 is pointed at
stderr for the duration of the call; the C buffer is flushed before it is pointed back.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

try:
    _LIBC = ctypes.CDLL(None)
except OSError:  # pragma: no cover - no C library to flush (not on Linux/macOS)
    _LIBC = None


def _flush_c_stdout() -> None:
    if _LIBC is not None:
        _LIBC.fflush(None)


@contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Inside the block, whatever C code writes to fd 1 goes to fd 2."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # no real stdout (closed, or replaced without a fd)
        yield
        return
    try:
        _flush_c_stdout()
        os.dup2(2, 1)
        yield
    finally:
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)
