"""The setuptools commands that compile the native core at install time and tag the wheel with the
platform of the host library inside it (``[tool.setuptools.cmdclass]`` in pyproject.toml). Loaded by
setuptools on its own, before syncobs is importable; never imported by syncobs itself.

``SYNCOBS_WHEEL_PLATFORM`` (a key of ``build.WHEEL_PLATFORMS``, e.g. ``win_amd64``) cross-compiles
the host library of a wheel for that platform; unset, the wheel is this machine's. The package has
no CPython extension, so the tag is ``py3-none-<platform>``.
"""

import importlib.util
import os
import sys
from pathlib import Path

from setuptools.command.bdist_wheel import bdist_wheel
from setuptools.command.build_py import build_py

_spec = importlib.util.spec_from_file_location("_syncobs_native_build", Path(__file__).with_name("build.py"))
_build = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _build  # build.py's dataclass looks its module up
_spec.loader.exec_module(_build)

__all__ = ["BuildPy", "BdistWheel", "wheel_platform"]


def wheel_platform() -> str | None:
    """``$SYNCOBS_WHEEL_PLATFORM``, checked, or this machine's tag (None where no tag is known)."""
    chosen = os.environ.get("SYNCOBS_WHEEL_PLATFORM", "").strip()
    if not chosen:
        return _build.host_wheel_platform()
    if chosen not in _build.WHEEL_PLATFORMS:
        raise _build.NativeBuildError(f"SYNCOBS_WHEEL_PLATFORM={chosen!r} is no wheel platform of syncobs: "
                                      f"expected one of {', '.join(_build.WHEEL_PLATFORMS)}")
    return chosen


class BuildPy(build_py):
    """``build_py`` that also compiles the native core: into the source tree for an editable
    install (for this machine), into the build folder for a wheel (for :func:`wheel_platform`)."""

    def run(self) -> None:
        super().run()
        plat = wheel_platform()
        if self.editable_mode:
            if plat != _build.host_wheel_platform():
                raise _build.NativeBuildError(f"an editable install runs on this machine: SYNCOBS_WHEEL_PLATFORM="
                                              f"{plat} is for building wheels only")
            dest, plat = _build.BUILD_DIR, None
        else:
            dest = Path(self.build_lib) / "syncobs" / "native" / "_build"
        _build.build_all(dest, wheel_platform=plat, log=lambda line: print(f"syncobs: {line}", flush=True))
        self._native = dest

    def get_outputs(self, include_bytecode=True):
        outputs = super().get_outputs(include_bytecode)
        dest = getattr(self, "_native", None)
        if dest is not None and not self.editable_mode:
            outputs += [str(p) for p in dest.rglob("*") if p.is_file()]
        return outputs


class BdistWheel(bdist_wheel):
    """``bdist_wheel`` tagged ``py3-none-<platform>`` of the host library it carries (not pure)."""

    def finalize_options(self) -> None:
        # no extension module, but a platform's binary: build and install then use the platform folder
        # (not .data/purelib) and the wheel is not pure
        self.distribution.has_ext_modules = lambda: True
        super().finalize_options()
        plat = wheel_platform()
        if plat is not None:
            self.plat_name_supplied = True
            self.plat_name = plat

    def get_tag(self):
        plat = wheel_platform()
        return "py3", "none", plat if plat is not None else super().get_tag()[2]
