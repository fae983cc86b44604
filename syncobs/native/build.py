"""Compiling the native core with zig (the ``ziglang`` package): no system compiler needed.

What is built, and when (at ``pip install``, by the setuptools command below; or by hand with
``python syncobs/native/build.py`` from an environment that has ``ziglang``):

- ``_build/host/libsyncobs.<so|dylib|dll>``: the core, the master loop, the error measures, the
  measurement reader and the FMI layer, for this machine; loaded by :mod:`syncobs.native` with ctypes;
- ``_build/fmu/<platform>/syncobs_fmu.<ext>``: the core and the FMI layer for every FMI platform
  (linux64 against glibc 2.17, win64, darwin64 as a universal x86_64 + arm64 binary), which
  ``build_fmu.py --native`` only packs into FMUs;
- ``_build/manifest.json``: the hash of the sources the binaries were built from.

It uses the standard library only: setuptools loads it (through :mod:`.setup_command`) before
syncobs is importable.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import importlib.util
import json
import os
import platform
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["HERE", "BUILD_DIR", "CORE_SOURCES", "FMU_SOURCES", "HOST_SOURCES", "FMU_PLATFORMS", "source_hash",
           "host_library_name", "fmu_binary_name", "build_all", "zig_command", "NativeBuildError", "MACOS_MIN"]

HERE = Path(__file__).resolve().parent
BUILD_DIR = HERE / "_build"

CORE_SOURCES = ("layout.c", "linalg.c", "constants.c", "laws.c", "solver.c", "stepper.c", "adaptive.c")
"""The numerics (DESIGN §2–§4)."""
FMU_SOURCES = ("fmi2.c", "fmu_mechanics.c", "fmu_observer.c", "fmu_plant.c", "fmu_replay.c", "fmu_adaptive.c",
               "sensors.c", "csv.c")
"""The FMI 2.0 layer of the native FMUs, the measurement reader and the sensor stage."""
HOST_SOURCES = CORE_SOURCES + FMU_SOURCES + ("metrics.c", "loop.c")
"""Everything Python calls through ctypes."""
HEADERS = ("syncobs.h", "core.h", "fmu.h", "sensors.h", "csv.h", "so_prefix.h")

FMU_PLATFORMS = {
    "linux64": ("x86_64-linux-gnu.2.17",),
    "win64": ("x86_64-windows-gnu",),
    "darwin64": ("x86_64-macos.11.0", "aarch64-macos.11.0"),
}
"""FMI platform folder → zig targets (darwin64 gets one universal binary of both). The floors are
pinned: glibc 2.17 on Linux, macOS 11.0 on both Mach-O slices (zig's default is the newest macOS)."""

MACOS_MIN = "11.0"
"""The oldest macOS the darwin64 binaries load on (their LC_BUILD_VERSION ``minos``)."""

_EXT = {"linux": ".so", "windows": ".dll", "macos": ".dylib"}
# The loops run over n, m, p of a few: vectorized loop prologues would cost more than they save.
_CFLAGS = ["-std=c99", "-O2", "-fno-vectorize", "-fno-slp-vectorize", "-g0", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra", "-Wpedantic",
           "-Werror"]


class NativeBuildError(RuntimeError):
    """The native core could not be compiled."""


def _os_of(target: str) -> str:
    return target.split("-")[1].split(".")[0]


def fmu_binary_name(fmu_platform: str, model_identifier: str) -> str:
    """File name of an FMU's binary on an FMI platform."""
    return model_identifier + {"linux64": ".so", "win64": ".dll", "darwin64": ".dylib"}[fmu_platform]


def _host_target() -> str | None:
    """The zig target of this machine (x86_64 Linux: the same glibc 2.17 target as the FMUs, so
    that the host library and the linux64 FMU binary are the same code), or None for zig's native."""
    machine = platform.machine().lower()
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return "x86_64-linux-gnu.2.17"
    if sys.platform.startswith("linux") and machine in ("aarch64", "arm64"):
        return "aarch64-linux-gnu.2.17"
    if sys.platform == "darwin":
        return ("aarch64" if machine == "arm64" else "x86_64") + "-macos." + MACOS_MIN
    if sys.platform == "win32":
        return "x86_64-windows-gnu"
    return None


def host_library_name() -> str:
    """File name of the host library on this machine."""
    return "libsyncobs" + (".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so")


def source_hash() -> str:
    """SHA-256 over the C sources and headers (and this file): what the binaries were built from."""
    h = hashlib.sha256()
    files = sorted({*HOST_SOURCES, *HEADERS, *(p.name for p in HERE.glob("*.c")), *(p.name for p in HERE.glob("*.h"))})
    for name in files:
        h.update(name.encode())
        h.update((HERE / name).read_bytes())
    for p in sorted((HERE / "fmi2").glob("*.h")):
        h.update(p.read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()


def zig_command() -> list[str]:
    """The command that runs zig: ``$SYNCOBS_ZIG``, or the ``ziglang`` package of this interpreter."""
    if os.environ.get("SYNCOBS_ZIG"):
        return shlex.split(os.environ["SYNCOBS_ZIG"])
    # ``python -m ziglang`` needs ziglang/__main__.py: PyPI's empty 0.0.0 placeholder imports but has none
    try:
        runnable = importlib.util.find_spec("ziglang.__main__") is not None
    except ImportError:
        runnable = False
    if not runnable:
        raise NativeBuildError(
            "no zig compiler: the native core is compiled with the 'ziglang' package at install time "
            "(pip install -e . or pip install . installs it in the build environment); to rebuild by hand, "
            "pip install ziglang or set SYNCOBS_ZIG to a zig command")
    return [sys.executable, "-m", "ziglang"]


def _compile(zig: list[str], target: str | None, sources, out: Path) -> None:
    host_library = out.name.startswith("libsyncobs")
    cmd = zig + ["cc"] + (["-target", target] if target else []) + _CFLAGS + ["-shared"]
    if host_library:
        cmd.append("-DSO_EXPORT_API")  # the so_* functions Python calls; an FMU exports its fmi2 functions only
    os_name = _os_of(target) if target else ("windows" if sys.platform == "win32" else "macos"
                                              if sys.platform == "darwin" else "linux")
    if os_name != "windows":
        cmd.append("-fPIC")
    cmd += ["-I", str(HERE), "-I", str(HERE / "fmi2")] + [str(HERE / s) for s in sources] + ["-o", str(out)]
    if os_name == "linux":
        cmd.append("-lm")
    if os_name == "macos":
        name = "libsyncobs" if host_library else "syncobs_fmu"
        cmd.append(f"-Wl,-install_name,@rpath/{name}.dylib")
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out.parent)
    if proc.returncode != 0:
        raise NativeBuildError(f"zig cc for {target or 'the host'} failed:\n{proc.stderr.strip()}")


def _fat_macho(thin: list[Path], out: Path) -> None:
    """A universal (fat) Mach-O from thin binaries of different architectures: the fat header
    (magic 0xcafebabe, big-endian ``fat_arch`` entries) and each slice aligned to 2^14."""
    align = 14
    slices = []
    for path in thin:
        data = path.read_bytes()
        magic, cputype, cpusubtype = struct.unpack("<III", data[:12])
        if magic != 0xFEEDFACF:
            raise NativeBuildError(f"{path} is not a 64-bit Mach-O file")
        slices.append((cputype, cpusubtype, data))
    page = 1 << align
    placed, end = [], page
    for cputype, cpusubtype, data in slices:
        start = -(-end // page) * page
        placed.append((cputype, cpusubtype, start, data))
        end = start + len(data)
    blob = bytearray(end)
    blob[:8] = struct.pack(">II", 0xCAFEBABE, len(slices))
    for i, (cputype, cpusubtype, start, data) in enumerate(placed):
        blob[8 + 20 * i:28 + 20 * i] = struct.pack(">IIIII", cputype, cpusubtype, start, len(data), align)
        blob[start:start + len(data)] = data
    out.write_bytes(bytes(blob))


def build_all(dest: Path | None = None, *, fmu_platforms=tuple(FMU_PLATFORMS), log=None) -> Path:
    """Compile the host library and the FMU binaries into ``dest`` (default: ``_build`` beside the sources).

    Returns
    -------
    Path
        The folder, with ``manifest.json`` written last (a half-done build has none).
    """
    say = log or (lambda line: None)
    dest = Path(dest).resolve() if dest is not None else BUILD_DIR  # zig runs in the output folder
    zig = zig_command()
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "host").mkdir(parents=True)
    jobs = [(_host_target(), HOST_SOURCES, dest / "host" / host_library_name())]
    thin: dict[str, list[Path]] = {}
    with tempfile.TemporaryDirectory(prefix="syncobs_zig_") as tmp:
        for plat in fmu_platforms:
            (dest / "fmu" / plat).mkdir(parents=True)
            for target in FMU_PLATFORMS[plat]:
                out = Path(tmp) / f"{target}{_EXT[_os_of(target)]}"
                thin.setdefault(plat, []).append(out)
                jobs.append((target, CORE_SOURCES + FMU_SOURCES, out))
        say(f"compiling the native core with zig for {len(jobs)} targets …")
        with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
            for future in [pool.submit(_compile, zig, *job) for job in jobs]:
                future.result()
        for plat, files in thin.items():
            out = dest / "fmu" / plat / fmu_binary_name(plat, "syncobs_fmu")
            if plat == "darwin64":
                _fat_macho(files, out)
            else:
                shutil.copyfile(files[0], out)
    manifest = {"sources": source_hash(), "host_target": _host_target() or "native",
                "fmu_platforms": list(fmu_platforms)}
    (dest / "manifest.json").write_text(json.dumps(manifest, indent=1), encoding="utf-8")
    say(f"native core built into {dest}")
    return dest


if __name__ == "__main__":
    build_all(log=print)
