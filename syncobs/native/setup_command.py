"""The setuptools command that compiles the native core at install time (``[tool.setuptools.cmdclass]``
in pyproject.toml). Loaded by setuptools on its own, before syncobs is importable; never imported by
syncobs itself."""

import importlib.util
from pathlib import Path

from setuptools.command.build_py import build_py

_spec = importlib.util.spec_from_file_location("_syncobs_native_build", Path(__file__).with_name("build.py"))
_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_build)

__all__ = ["BuildPy"]


class BuildPy(build_py):
    """``build_py`` that also compiles the native core: into the source tree for an editable
    install, into the build folder for a wheel."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            dest = _build.BUILD_DIR
        else:
            dest = Path(self.build_lib) / "syncobs" / "native" / "_build"
        _build.build_all(dest, log=lambda line: print(f"syncobs: {line}", flush=True))
        self._native = dest

    def get_outputs(self, include_bytecode=True):
        outputs = super().get_outputs(include_bytecode)
        dest = getattr(self, "_native", None)
        if dest is not None and not self.editable_mode:
            outputs += [str(p) for p in dest.rglob("*") if p.is_file()]
        return outputs
