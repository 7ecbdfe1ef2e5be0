"""Importing and connecting pybullet without its C-level chatter (build banner, URDF warnings)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Send file descriptors 1 and 2 to /dev/null for the duration (C code bypasses sys.stdout)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.close(null)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # drop what C stdio still buffers
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def import_pybullet():
    with quiet_c_output():
        import pybullet

    return pybullet


def connect_direct():
    """(pybullet module, client id) of a new headless physics server."""
    p = import_pybullet()
    with quiet_c_output():
        client = p.connect(p.DIRECT)
    return p, client
