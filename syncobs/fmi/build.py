"""Building the FMUs of :data:`.interface.FMUS`, in two kinds from one declaration per FMU (:mod:`.interface`).

- **pythonfmu** (``build_fmus(..., native=False)``): the scripts in fmu_src/ packed by pythonfmu
  with the syncobs package (which brings the host build of the native core) in the resources;
  for Python hosts.
- **native** (``native=True``): no Python inside. The C core and FMI layer compiled at install
  time for linux64 (glibc 2.17), win64 and darwin64 (x86_64 + arm64), and the C sources
  (``sources/``, listed in ``<SourceFiles>``) so that any host can compile it; building only
  packs. With ``fmi="3.0"``: the FMI 3.0 FMUs of the same declaration (``<name>_fmi3.fmu``: arrays,
  the FMI 3.0 layer fmi3.c, the sources listed in ``sources/buildDescription.xml``).

Both carry in ``resources/``: the binding file (variables → fields of the C layer), the
``[system]`` table the FMU was sized for (``model.toml``) and, for the replay, an embedded
measurement (``data.csv``).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

from .. import __version__, native
from ..measurement import read_measurement, write_csv
from ..model import VibroImpactSystem, paper_2dof
from ..outputs import atomic_write
from ..native.build import (CORE_SOURCES, FMI2_HEADERS, FMI3_HEADERS, FMU_BINARY, FMU_PLATFORMS, HERE as NATIVE_DIR,
                            fmu_binary_name)
from ..shipped import package_dir
from .description import (BINDING_FILE, FMI_VERSIONS, binding_text, build_description, guid_of, model_description,
                          model_description_bytes)
from .interface import DEFAULT_STEP, FMUS, interface_of, record_of

__all__ = ["MODEL_RESOURCE", "DATA_RESOURCE", "LICENSE_MEMBER", "FMI2_HEADERS_LICENSE", "FMI3_HEADERS_LICENSE",
           "FMI3_PLATFORMS",
           "fmu_file_name",
           "license_file", "build_fmus", "interface_markdown", "description_of"]

MODEL_RESOURCE = "model.toml"
"""File in an FMU's resources holding the ``[system]`` table it was built for."""

DATA_RESOURCE = "data.csv"
"""File in the replay FMU's resources holding a measurement embedded at build time (SO_EMBEDDED_DATA)."""

def description_of(model_name: str, kind: str, system: VibroImpactSystem, guid: str,
                   default_experiment: dict[str, float], fmi_version: str = "2.0"):
    """The modelDescription element of one FMU of a kind (``"pythonfmu"`` or ``"native"``) and FMI version."""
    specs = interface_of(model_name, system)
    sources = _source_files(fmi_version) if kind == "native" and fmi_version == "2.0" else None
    return model_description(
        model_name, record_of(model_name).description, specs, guid,
        generation_tool=(f"PythonFMU 0.7 (syncobs {__version__})" if kind == "pythonfmu"
                         else f"syncobs {__version__} (native C core)"),
        needs_execution_tool=kind == "pythonfmu", default_experiment=default_experiment,
        source_files=[p for p in sources if p.endswith(".c")] if sources else None,
        interpolates_inputs=kind == "native", fmi_version=fmi_version)


LICENSE_MEMBER = "documentation/licenses/LICENSE"
"""Member of every FMU holding syncobs' license (the repository's LICENSE, MIT)."""

FMI2_HEADERS_LICENSE = "fmi2_headers_LICENSE.txt"
"""File in a native FMU's ``sources/`` (and ``documentation/licenses/``) holding the license of the FMI 2.0 headers
shipped there (third party: syncobs/native/third_party/fmi2/README)."""

FMI3_HEADERS_LICENSE = "fmi3_headers_LICENSE.txt"
"""The same for the FMI 3.0 headers of an FMI 3.0 FMU (syncobs/native/third_party/fmi3/README)."""


FMI3_PLATFORMS = {"linux64": ("x86_64-linux",), "win64": ("x86_64-windows",),
                  "darwin64": ("x86_64-darwin", "aarch64-darwin")}
"""The FMI 2.0 platform of each native binary → the FMI 3.0 platform tuples (binaries/<tuple>/) it serves: the
universal darwin64 binary is both macOS ones."""


def fmu_file_name(model_name: str, fmi_version: str = "2.0") -> str:
    """The file an FMU is built into: ``SyncObserver.fmu``, ``SyncObserver_fmi3.fmu``."""
    return f"{model_name}.fmu" if fmi_version == "2.0" else f"{model_name}_fmi3.fmu"


def license_file() -> Path:
    """syncobs' LICENSE: the source tree's (a checkout or an editable install), else the one an installed wheel
    carries in its metadata (``license-files``)."""
    tree = package_dir().parent
    if (tree / "pyproject.toml").is_file() and (tree / "LICENSE").is_file():
        return tree / "LICENSE"
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        files = distribution("syncobs").files or []
    except PackageNotFoundError:
        files = []
    for f in files:
        if f.name == "LICENSE" and "licenses" in f.parts:
            return Path(f.locate())
    raise FileNotFoundError(f"syncobs' LICENSE is neither in the source tree {tree} nor in the installed metadata")


def _header_dirs(fmi_version: str) -> list[Path]:
    """Where the headers of a native FMU's sources are: the core's, the FMI 2.0 headers (fmu.h takes its types
    from them) and, for FMI 3.0, the FMI 3.0 headers."""
    return [NATIVE_DIR, NATIVE_DIR / FMI2_HEADERS] + ([NATIVE_DIR / FMI3_HEADERS] if fmi_version == "3.0" else [])


def _source_files(fmi_version: str = "2.0") -> list[str]:
    """What ``sources/`` of a native FMU holds: the C files of the FMU and every header they include."""
    headers = [p.name for folder in _header_dirs(fmi_version) for p in sorted(folder.glob("*.h"))]
    return list(CORE_SOURCES + FMU_BINARY[fmi_version][1]) + headers


def _stage_resources(folder: Path, model_name: str, kind: str, system: VibroImpactSystem,
                     data_csv: Path | None, fmi_version: str = "2.0") -> tuple[str, dict[str, float]]:
    """Write an FMU's resources (binding, model, data); return its GUID and default experiment."""
    folder.mkdir(parents=True, exist_ok=True)
    specs = interface_of(model_name, system)
    experiment = {"startTime": 0.0, "stepSize": DEFAULT_STEP}
    extra = ""
    if record_of(model_name).embeds_data and data_csv is not None:
        shutil.copyfile(data_csv, folder / DATA_RESOURCE)
        meas = read_measurement(data_csv, n=system.n)
        experiment = {"startTime": float(meas.t[0]), "stopTime": float(meas.t[-1]), "stepSize": meas.h}
        extra = hashlib.sha256((folder / DATA_RESOURCE).read_bytes()).hexdigest()
    guid = guid_of(model_name, kind if fmi_version == "2.0" else f"{kind} FMI {fmi_version}", specs,
                   extra + system.to_toml())
    (folder / BINDING_FILE).write_text(binding_text(model_name, specs, (system.n, system.r, system.m, system.p),
                                                    guid, experiment, fmi_version), encoding="utf-8")
    (folder / MODEL_RESOURCE).write_text(system.to_toml("system"), encoding="utf-8")
    return guid, experiment


def _embedded_csv(data: Path | None, system: VibroImpactSystem, staging: Path) -> Path | None:
    """The measurement to embed, as the CSV of docs/design.md §8 (an MCAP file is converted)."""
    if data is None:
        return None
    meas = read_measurement(data, n=system.n)
    if meas.F.shape[1] != system.r or meas.chi.shape[1] != system.m:
        raise ValueError(f"{data}: {meas.F.shape[1]} force and {meas.chi.shape[1]} chi columns, "
                         f"the model has {system.r} inputs and {system.m} contacts")
    if Path(data).suffix.lower() == ".csv":
        return Path(data)
    out = staging / DATA_RESOURCE
    write_csv(meas, out)
    return out


def _stage_package(staging: Path) -> Path:
    dest = staging / "syncobs"
    native.lib()  # a stale build of the core is rebuilt (or refused) before it is copied
    # the package without what an installed syncobs carries besides (scripts, scenarios)
    shutil.copytree(package_dir(), dest,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "fmu", "fmu_src", "scenarios"))
    return dest


REQUIREMENTS_RESOURCE = "requirements.txt"
"""File in a pythonfmu FMU's resources listing what the host's Python needs (``pythonfmu deploy``)."""

def host_requirements(name: str) -> list[str]:
    """The requirement lines (as syncobs declares them) of the packages a pythonfmu FMU needs from its host."""
    from importlib.metadata import PackageNotFoundError, requires

    try:
        declared = requires("syncobs") or []
    except PackageNotFoundError:  # a source tree that is not installed: the names alone
        declared = []
    by_name = {}
    for line in declared:
        if "extra ==" not in line:
            spec = line.split(";")[0].strip()
            by_name[re.match(r"[A-Za-z0-9._-]+", spec).group(0).lower()] = spec
    return [by_name.get(pkg, pkg) for pkg in record_of(name).host_packages]


def _build_pythonfmu(fmu_src: Path, out: Path, name: str, system: VibroImpactSystem, data_csv: Path | None,
                     staging: Path, package: Path) -> Path:
    FmuBuilder = _installed_pythonfmu_builder()
    resources = staging / f"{name}.resources"
    _stage_resources(resources, name, "pythonfmu", system, data_csv)
    (resources / REQUIREMENTS_RESOURCE).write_text("\n".join(host_requirements(name)) + "\n", encoding="utf-8")
    project_files = [package] + sorted(resources.iterdir())
    documentation = staging / f"{name}.documentation"
    (documentation / "licenses").mkdir(parents=True)
    shutil.copyfile(license_file(), documentation / "licenses" / "LICENSE")
    built = Path(FmuBuilder.build_FMU(fmu_src / record_of(name).script, dest=staging / f"{name}.fmu",
                                      project_files=project_files, documentation_folder=documentation,
                                      canGetAndSetFMUstate=True, canSerializeFMUstate=True))
    fmu = out / built.name
    with atomic_write(fmu) as fh, built.open("rb") as src:
        shutil.copyfileobj(src, fh)
    return fmu


def _installed_pythonfmu_builder():
    """pythonfmu's builder, reading its Python files and wrapper binaries from the installed pythonfmu. A
    process that has run a pythonfmu FMU may have imported the copy inside that FMU's resources (the
    wrapper puts them first on sys.path): that copy has no binaries, and its folder is removed with the
    run's unpacked FMUs."""
    from importlib.metadata import distribution

    import pythonfmu.builder as builder

    installed = Path(distribution("pythonfmu").locate_file("pythonfmu"))
    if not (installed / "resources" / "binaries").is_dir():
        raise FileNotFoundError(f"no pythonfmu wrapper binaries in {installed}: reinstall pythonfmu")
    builder.HERE = installed
    return builder.FmuBuilder


def _build_native(out: Path, name: str, system: VibroImpactSystem, data_csv: Path | None, staging: Path,
                  fmi_version: str = "2.0") -> Path:
    resources = staging / f"{name}.native{fmi_version}"
    guid, experiment = _stage_resources(resources, name, "native", system, data_csv, fmi_version)
    md = description_of(name, "native", system, guid, experiment, fmi_version)
    path = out / fmu_file_name(name, fmi_version)
    licenses = {FMI2_HEADERS_LICENSE: NATIVE_DIR / FMI2_HEADERS / "LICENSE.txt"}
    if fmi_version == "3.0":
        licenses[FMI3_HEADERS_LICENSE] = NATIVE_DIR / FMI3_HEADERS / "LICENSE.txt"
    with atomic_write(path) as fh, zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", model_description_bytes(md))
        for plat in FMU_PLATFORMS:
            for folder in (plat,) if fmi_version == "2.0" else FMI3_PLATFORMS[plat]:
                zf.write(native.fmu_binary(plat, fmi_version), f"binaries/{folder}/{fmu_binary_name(plat, name)}")
        sources = _source_files(fmi_version)
        for f in sources:
            zf.write(next(d / f for d in _header_dirs(fmi_version) if (d / f).is_file()), f"sources/{f}")
        if fmi_version == "3.0":
            zf.writestr("sources/buildDescription.xml", model_description_bytes(
                build_description(name, [f for f in sources if f.endswith(".c")])))
        for member, license_text in licenses.items():
            zf.write(license_text, f"sources/{member}")
        zf.write(license_file(), LICENSE_MEMBER)
        for member, license_text in licenses.items():
            zf.write(license_text, f"documentation/licenses/{member}")
        for f in sorted(resources.iterdir()):
            zf.write(f, f"resources/{f.name}")
    return path


def build_fmus(fmu_src: str | Path, out: str | Path, model: VibroImpactSystem | None = None,
               data: str | Path | None = None,
               only: tuple[str, ...] | None = None, log=None, native: bool = False,
               fmi_version: str = "2.0") -> list[Path]:
    """Build the FMUs into ``out``.

    Parameters
    ----------
    fmu_src : Path
        The folder of the FMU scripts (pythonfmu kind).
    out : Path
        Destination folder (created).
    model : VibroImpactSystem, optional
        The system the observer, the plant and the replay are sized for (default: the paper preset).
    data : Path, optional
        A measurement file (CSV or syncobs MCAP) to embed in the replay FMU.
    only : tuple of str, optional
        Model names to build (default: all of :data:`.interface.FMUS`).
    log : callable, optional
        Receives progress lines.
    native : bool
        The native kind (no Python inside) instead of the pythonfmu kind.
    fmi_version : {"2.0", "3.0"}
        The FMI version of the native kind (the pythonfmu kind is FMI 2.0).

    Returns
    -------
    list of Path
        The FMU files.
    """
    say = log or (lambda line: None)
    fmu_src, out = Path(fmu_src), Path(out)
    data = Path(data) if data is not None else None
    model = model or paper_2dof()
    names = only or tuple(FMUS)
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    if fmi_version != "2.0" and not native:
        raise ValueError(f"FMI {fmi_version} FMUs are of the native kind only (pythonfmu makes FMI 2.0 FMUs)")
    unknown = sorted(set(names) - set(FMUS))
    if unknown:
        raise ValueError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(FMUS)}")
    out.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="syncobs_fmu_") as tmp:
        staging = Path(tmp)
        data_csv = _embedded_csv(data, model, staging)
        package = None if native else _stage_package(staging)
        for name in names:
            embed = data_csv if FMUS[name].embeds_data else None
            fmu = (_build_native(out, name, model, embed, staging, fmi_version) if native
                   else _build_pythonfmu(fmu_src, out, name, model, embed, staging, package))
            say(f"built {fmu} ({f'native, FMI {fmi_version}' if native else 'pythonfmu'})")
            built.append(fmu)
    return built


def interface_markdown(fmu: Path) -> str:
    """A markdown table of an FMU's variables, read from its modelDescription, in a collapsible
    ``<details>`` block (the interface tables of docs/fmus.md are these, verbatim)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))

    def cell(text) -> str:
        return str(text).replace("|", "\\|")

    lines = [f"<details><summary><b>{md.modelName}</b> — {md.description}</summary>", "",
             "| variable | causality | type | unit | start | description |",
             "|---|---|---|---|---|---|"]
    order = {"input": 0, "output": 1, "parameter": 2}
    for v in sorted(md.modelVariables, key=lambda v: order.get(v.causality, 3)):
        start = "" if v.start is None else str(v.start)
        kind = v.type
        if v.type == "Enumeration":
            items = {int(item.value): item.name for item in v.declaredType.items}
            kind = f"Enumeration {v.declaredType.name} ({', '.join(f'{k} {n}' for k, n in items.items())})"
            start = items.get(int(v.start), start) if v.start is not None else start
        lines.append(f"| `{v.name}` | {v.causality} | {cell(kind)} | {v.unit or ''} | {cell(start)} | "
                     f"{cell(v.description or '')} |")
    return "\n".join(lines + ["", "</details>"])