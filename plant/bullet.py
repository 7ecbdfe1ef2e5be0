"""Importing pybullet without its C-level chatter on stdout (build banner, URDF warnings)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null for the duration (C code bypasses sys.stdout)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers what pybullet printed; drop it here
        os.dup2(saved, 1)
        os.close(saved)


def import_pybullet():
    with quiet_stdout():
        import pybullet

    return pybullet


def connect_direct():
    """(pybullet module, client id) of a new headless physics server."""
    p = import_pybullet()
    with quiet_stdout():
        client = p.connect(p.DIRECT)
    return p, client
