"""The C layer of an exported FMU (fmi/shim.c): compiled at export with the system C compiler
against FMPy's FMI 2.0 headers, it becomes the FMU's binary and loads libpython and pythonfmu's
binary itself, so that a host that is not Python (a C master, an FMI tool) runs the FMU.

Without a C compiler, or with a Python built without a shared libpython, the FMU keeps pythonfmu's
binary alone, which runs only inside a Python host such as FMPy (:func:`add_shim` says why).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def libpython() -> Path | None:
    """This Python's shared libpython, or None when it is linked statically."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    return path if path.is_file() else None


def why_not() -> str | None:
    """Why the C layer cannot be built here (None: it can)."""
    if not sys.platform.startswith("linux"):
        return f"the C layer is built on Linux only (this is {sys.platform})"
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        return "no C compiler (gcc or cc) on the PATH"
    if libpython() is None:
        return "this Python has no shared libpython (built without --enable-shared)"
    return None


def compile_shim(model_id: str, out: Path) -> Path:
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    cc = shutil.which("gcc") or shutil.which("cc")

    def quoted(text: str) -> str:
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    cmd = [cc, "-shared", "-fPIC", "-O2", "-I", str(headers), f"-DCOSIM_FMU_ID={model_id}",
           f"-DCOSIM_LIBPYTHON={quoted(str(libpython()))}", f"-DCOSIM_PYTHON={quoted(sys.executable)}",
           "-o", str(out), str(HERE / "shim.c"), "-ldl", "-lpthread"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the C layer did not compile: {done.stderr.strip().splitlines()[-1:]}")
    return out


def add_shim(fmu: Path, model_id: str) -> str | None:
    """Make the C layer fmu's Linux binary (pythonfmu's moves beside it); the reason if it cannot."""
    reason = why_not()
    if reason is not None:
        print(f"cosim fmu: {fmu.name} runs in Python hosts only: {reason}", file=sys.stderr)
        return reason
    binary = f"binaries/linux64/{model_id}.so"
    with tempfile.TemporaryDirectory(prefix="cosim-shim-") as tmp:
        shim = compile_shim(model_id, Path(tmp) / "shim.so")
        rebuilt = Path(tmp) / "rebuilt.fmu"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item)
                if item.filename == binary:
                    dst.writestr(f"binaries/linux64/{model_id}_pythonfmu.so", data)
                    dst.write(shim, binary)
                else:
                    dst.writestr(item, data)
        shutil.move(rebuilt, fmu)
    return None
