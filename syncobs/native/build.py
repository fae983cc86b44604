"""Compiling the native core with zig (the ``ziglang`` package): no system compiler needed.

What is built, and when (at ``pip install``, by the setuptools command below; or by hand with
``python syncobs/native/build.py`` from an environment that has ``ziglang``):

- ``_build/host/libsyncobs.<so|dylib|dll>``: the core, the master loop, the error measures, the
  measurement reader and the FMI layer, for this machine; loaded by :mod:`syncobs.native` with ctypes;
- ``_build/fmu/<platform>/syncobs_fmu.<ext>``: the core and the FMI 2.0 layer for every FMI platform
  (linux64 against glibc 2.17, win64, darwin64 as a universal x86_64 + arm64 binary), which
  ``build_fmu.py --native`` only packs into FMUs; ``syncobs_fmu3.<ext>`` beside it: the same with the
  FMI 3.0 layer (``build_fmu.py --native --fmi 3``);
- ``_build/manifest.json``: the hash of the sources the binaries were built from, and per binary the
  hash of what went into it (its zig command, its C files and the headers they include): a build
  compiles only the binaries whose hash changed, all of them in parallel.

A wheel carries one host library: the platform's (``SYNCOBS_WHEEL_PLATFORM``, one of
:data:`WHEEL_PLATFORMS`, cross-compiled; default this machine's), and the FMU binaries of all three.

It uses the standard library only: setuptools loads it (through :mod:`.setup_command`) before
syncobs is importable.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import importlib.util
import json
import os
import platform
import re
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["HERE", "FMI2_HEADERS", "FMI3_HEADERS", "BUILD_DIR", "CORE_SOURCES", "FMU_SOURCES", "FMU3_SOURCES",
           "FMU_BINARY", "HOST_SOURCES", "FMU_PLATFORMS", "source_hash", "host_library_name", "fmu_binary_name",
           "build_all", "zig_command", "NativeBuildError", "MACOS_MIN", "WHEEL_PLATFORMS", "host_wheel_platform"]

HERE = Path(__file__).resolve().parent
FMI2_HEADERS = Path("third_party", "fmi2")
"""The folder below :data:`HERE` of the FMI 2.0 headers of the standard, unmodified (third party: its README and
LICENSE.txt)."""
FMI3_HEADERS = Path("third_party", "fmi3")
"""The same for the FMI 3.0 headers."""
BUILD_DIR = HERE / "_build"

CORE_SOURCES = ("layout.c", "linalg.c", "constants.c", "laws.c", "solver.c", "stepper.c", "adaptive.c")
"""The numerics (docs/design.md §2–§4)."""
FMU_SOURCES = ("fmi2.c", "fmu_instance.c", "fmu_mechanics.c", "fmu_observer.c", "fmu_plant.c", "fmu_replay.c", "fmu_adaptive.c",
               "sensors.c", "csv.c")
"""The FMI 2.0 layer of the native FMUs, the measurement reader and the sensor stage."""
FMU3_SOURCES = tuple("fmi3.c" if s == "fmi2.c" else s for s in FMU_SOURCES)
"""The same with the FMI 3.0 layer instead: an FMU binary exports the functions of its FMI version only."""
FMU_BINARY = {"2.0": ("syncobs_fmu", FMU_SOURCES), "3.0": ("syncobs_fmu3", FMU3_SOURCES)}
"""FMI version → the name of its FMU binaries in ``_build/fmu/<platform>/`` and the FMI layer sources in them
(with :data:`CORE_SOURCES`)."""
HOST_SOURCES = CORE_SOURCES + FMU_SOURCES + ("metrics.c", "loop.c", "blockenc.c")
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

WHEEL_PLATFORMS = {
    "manylinux2014_x86_64": ("x86_64-linux-gnu.2.17",),
    "manylinux2014_aarch64": ("aarch64-linux-gnu.2.17",),
    "win_amd64": ("x86_64-windows-gnu",),
    "macosx_11_0_x86_64": ("x86_64-macos.11.0",),
    "macosx_11_0_arm64": ("aarch64-macos.11.0",),
    "macosx_11_0_universal2": ("x86_64-macos.11.0", "aarch64-macos.11.0"),
}
"""Wheel platform tag → zig targets of its host library. The tags state the same floors as the
targets: manylinux2014 is glibc 2.17, macosx_11_0 is ``minos`` 11.0."""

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


def host_wheel_platform() -> str | None:
    """The wheel platform tag of this machine's host library, or None where no tag is known."""
    target = _host_target()
    return next((plat for plat, targets in WHEEL_PLATFORMS.items() if targets == (target,)), None)


def host_library_name(os_name: str | None = None) -> str:
    """File name of the host library on ``os_name`` (zig's name: linux, windows, macos; default this machine)."""
    if os_name is None:
        os_name = "windows" if sys.platform == "win32" else "macos" if sys.platform == "darwin" else "linux"
    return "libsyncobs" + _EXT[os_name]


def source_hash() -> str:
    """SHA-256 over the C sources and headers (and this file): what the binaries were built from."""
    h = hashlib.sha256()
    files = sorted({*HOST_SOURCES, *HEADERS, *(p.name for p in HERE.glob("*.c")), *(p.name for p in HERE.glob("*.h"))})
    for name in files:
        h.update(name.encode())
        h.update((HERE / name).read_bytes())
    for p in sorted((HERE / FMI2_HEADERS).glob("*.h")) + sorted((HERE / FMI3_HEADERS).glob("*.h")):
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


def _zig_settings(zig: list[str]) -> dict:
    """``zig env``'s lib folder and global cache folder (Paths) and version, those it states."""
    proc = subprocess.run(zig + ["env"], capture_output=True, text=True, cwd=HERE)
    if proc.returncode != 0:
        return {}
    # ZON (.name = "text") from zig 0.14 on, JSON ("name": "text") before
    found = dict(re.findall(r'\.?"?(lib_dir|global_cache_dir|version)"?\s*[=:]\s*("(?:[^"\\]|\\.)*")', proc.stdout))
    settings = {key: json.loads(text) for key, text in found.items()}
    return {key: HERE / value if key != "version" else value for key, value in settings.items()}


def _zig_env(zig: list[str]) -> dict[str, str] | None:
    """The environment for the ``ziglang`` package's zig: ``ZIG_LIB_DIR`` at a stable copy of its lib folder.

    zig keys its global cache of libc parts (the mingw CRT and compiler-rt of win64, the glibc 2.17
    stubs) by the path of its lib folder. pip builds in a temporary environment of a new name each
    time, so without a stable lib folder every ``pip install`` compiles those again, which costs more
    than the project's own sources. The copy (hard links where the file system allows) lives in zig's
    global cache, one per zig version, made once and renamed into place whole. None (zig's own
    settings) for a ``$SYNCOBS_ZIG`` command, a ``$ZIG_LIB_DIR`` already set, or where it cannot be made.
    """
    if os.environ.get("SYNCOBS_ZIG") or os.environ.get("ZIG_LIB_DIR"):
        return None
    fields = _zig_settings(zig)
    if not {"lib_dir", "global_cache_dir", "version"} <= fields.keys() or not fields["lib_dir"].is_dir():
        return None
    lib_dir = fields["lib_dir"]
    stable = fields["global_cache_dir"] / "syncobs" / f"zig-lib-{fields['version']}"
    complete = stable / ".syncobs-complete"
    if not complete.is_file():
        part = stable.with_name(f"{stable.name}.{os.getpid()}.part")

        def link_or_copy(src, dst):
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)

        try:
            shutil.rmtree(part, ignore_errors=True)
            shutil.copytree(lib_dir, part, copy_function=link_or_copy)
            (part / complete.name).write_text(str(lib_dir), encoding="utf-8")
            os.rename(part, stable)
        except OSError:
            shutil.rmtree(part, ignore_errors=True)
            if not complete.is_file():  # another build renamed its copy into place first, or none can be made
                return None
    return {**os.environ, "ZIG_LIB_DIR": str(stable)}


def _command(zig: list[str], target: str | None, sources, out: Path) -> list[str]:
    host_library = out.name.startswith("libsyncobs")
    cmd = zig + ["cc"] + (["-target", target] if target else []) + _CFLAGS + ["-shared"]
    if host_library:
        cmd.append("-DSO_EXPORT_API")  # the so_* functions Python calls; an FMU exports its fmi2 functions only
    os_name = _os_of(target) if target else ("windows" if sys.platform == "win32" else "macos"
                                              if sys.platform == "darwin" else "linux")
    if os_name != "windows":
        # no compiler-rt: the binaries are byte-identical without it (the code needs none of its builtins;
        # macOS's libSystem has them), and compiling it for a cold zig cache costs more than the sources.
        # Windows keeps it: zig's own libc parts there call into it.
        cmd += ["-fPIC", "-rtlib=none"]
    cmd += ["-I", str(HERE), "-I", str(HERE / FMI2_HEADERS), "-I", str(HERE / FMI3_HEADERS)]
    cmd += [str(HERE / s) for s in sources] + ["-o", str(out)]
    if os_name == "linux":
        cmd.append("-lm")
    if os_name == "macos":
        cmd.append(f"-Wl,-install_name,@rpath/{out.name}")
    return cmd


def _compile(cmd: list[str], target: str | None, out: Path, env: dict[str, str] | None = None) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out.parent, env=env)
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


_INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.MULTILINE)


def _inputs(sources) -> list[Path]:
    """The C files and every local header they include, directly or through another header."""
    found: dict[Path, None] = {}
    todo = [HERE / s for s in sources]
    while todo:
        path = todo.pop()
        if path in found:
            continue
        found[path] = None
        for name in _INCLUDE.findall(path.read_text(encoding="utf-8", errors="replace")):
            todo += [d / name for d in (path.parent, HERE, HERE / FMI2_HEADERS, HERE / FMI3_HEADERS)
                     if (d / name).is_file()][:1]
    return sorted(found)


def _zig_version(zig: list[str]) -> str:
    proc = subprocess.run(zig + ["version"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeBuildError(f"{shlex.join(zig)} version failed: {proc.stderr.strip()}")
    return proc.stdout.strip()


@dataclasses.dataclass(frozen=True)
class _Binary:
    """One built file: its path under the build folder, and one zig compile per Mach-O slice."""

    key: str
    targets: tuple
    sources: tuple

    def commands(self, zig: list[str], tmp: Path) -> list[tuple[str | None, list[str], Path]]:
        name = Path(self.key).name
        return [(t, _command(zig, t, self.sources, tmp / str(i) / name), tmp / str(i) / name)
                for i, t in enumerate(self.targets)]

    def digest(self, zig_version: str) -> str:
        """SHA-256 of the zig version, the commands (paths made relative) and every input file."""
        h = hashlib.sha256(zig_version.encode())
        for _, cmd, _ in self.commands(["zig"], Path("@out")):
            h.update(json.dumps([c.replace(str(HERE), "@src") for c in cmd]).encode())
        for path in _inputs(self.sources):
            h.update(str(path.relative_to(HERE)).encode() + b"\0")
            h.update(path.read_bytes())
        return h.hexdigest()


def _binaries(fmu_platforms, wheel_platform: str | None) -> list[_Binary]:
    if wheel_platform is None:
        host_targets = (_host_target(),)
    elif wheel_platform in WHEEL_PLATFORMS:
        host_targets = WHEEL_PLATFORMS[wheel_platform]
    else:
        raise NativeBuildError(f"unknown wheel platform {wheel_platform!r}: expected one of "
                               f"{', '.join(WHEEL_PLATFORMS)}")
    host_os = _os_of(host_targets[0]) if host_targets[0] else None
    binaries = [_Binary(f"host/{host_library_name(host_os)}", host_targets, HOST_SOURCES)]
    for plat in fmu_platforms:
        if plat not in FMU_PLATFORMS:
            raise NativeBuildError(f"unknown FMI platform {plat!r}: expected one of {', '.join(FMU_PLATFORMS)}")
        for binary, layer in FMU_BINARY.values():
            binaries.append(_Binary(f"fmu/{plat}/{fmu_binary_name(plat, binary)}", FMU_PLATFORMS[plat],
                                    CORE_SOURCES + layer))
    return binaries


def _write_json(path: Path, data: dict) -> None:
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(data, indent=1), encoding="utf-8")
    os.replace(part, path)


def build_all(dest: Path | None = None, *, fmu_platforms=tuple(FMU_PLATFORMS), wheel_platform: str | None = None,
              log=None) -> Path:
    """Compile the host library and the FMU binaries into ``dest`` (default: ``_build`` beside the sources).

    A binary whose digest (see :class:`_Binary`) is the one ``manifest.json`` records, and whose file
    is there, is kept; the others are compiled, all at once, each into a temporary folder and then
    moved into place. Files of ``dest`` that are no binary of this build are removed.

    Parameters
    ----------
    wheel_platform
        A key of :data:`WHEEL_PLATFORMS`: the host library is cross-compiled for it; None: this machine.

    Returns
    -------
    Path
        The folder, with ``manifest.json``'s ``sources`` written last (a half-done build has none).
    """
    say = log or (lambda line: None)
    dest = Path(dest).resolve() if dest is not None else BUILD_DIR  # zig runs in the output folder
    zig = zig_command()
    binaries = _binaries(fmu_platforms, wheel_platform)
    manifest_path = dest / "manifest.json"
    try:
        built = json.loads(manifest_path.read_text(encoding="utf-8")).get("binaries", {})
    except (OSError, ValueError, AttributeError):
        built = {}
    version = _zig_version(zig)
    digests = {b.key: b.digest(version) for b in binaries}
    todo = [b for b in binaries if built.get(b.key) != digests[b.key] or not (dest / b.key).is_file()]
    keep = {b.key: digests[b.key] for b in binaries if b not in todo}
    dest.mkdir(parents=True, exist_ok=True)
    wanted = {dest / b.key for b in binaries} | {manifest_path}
    for path in sorted(dest.rglob("*"), reverse=True):
        if path.is_file() and path not in wanted:
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    state = {"binaries": keep}  # no "sources" until every binary is in place
    _write_json(manifest_path, state)
    env = _zig_env(zig) if todo else None
    if todo:
        say(f"compiling the native core with zig: {', '.join(b.key for b in todo)} "
            f"({len(binaries) - len(todo)} of {len(binaries)} up to date)")
    else:
        say(f"native core in {dest} is up to date")
    with tempfile.TemporaryDirectory(prefix="syncobs_zig_") as tmp, \
            concurrent.futures.ThreadPoolExecutor(max_workers=max(1, sum(len(b.targets) for b in todo))) as pool:
        pending = {}
        for b in todo:
            jobs = b.commands(zig, Path(tmp) / b.key.replace("/", "_"))
            for _, _, out in jobs:
                out.parent.mkdir(parents=True)
            pending[b] = [pool.submit(_compile, cmd, target, out, env) for target, cmd, out in jobs]
        errors = []
        for b, futures in pending.items():
            try:
                for future in futures:
                    future.result()
            except NativeBuildError as exc:
                errors.append(str(exc))
                continue
            outs = [out for _, _, out in b.commands(zig, Path(tmp) / b.key.replace("/", "_"))]
            target = dest / b.key
            target.parent.mkdir(parents=True, exist_ok=True)
            part = target.with_name(target.name + ".part")
            if len(outs) > 1:
                _fat_macho(outs, part)
            else:
                shutil.copyfile(outs[0], part)
            os.replace(part, target)
            state["binaries"][b.key] = digests[b.key]
            _write_json(manifest_path, state)
        if errors:
            raise NativeBuildError("\n".join(errors))
    state = {"sources": source_hash(), "host_target": "+".join(t or "native" for t in binaries[0].targets),
             "wheel_platform": wheel_platform or host_wheel_platform(), "fmu_platforms": list(fmu_platforms),
             **state}
    _write_json(manifest_path, state)
    say(f"native core built into {dest}")
    return dest


if __name__ == "__main__":
    build_all(log=print)
