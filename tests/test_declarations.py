"""The C boundary declared once: the headers against the library's exported symbols and the Python
declarations, and the blocks, modes, jump metrics and status codes looked up by name.

The headers are read as text here (a small parser for their one-prototype-per-declaration style) and
their C types mapped to ctypes by this file's own table, independently of syncobs.native.declarations."""

import ctypes
import re
import sys
from ctypes import POINTER, c_char_p, c_double, c_int, c_int8, c_int32, c_int64, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest

from syncobs import native
from syncobs.exceptions import NativeNameError
from syncobs.native import declarations

NATIVE = Path(native.__file__).parent
HEADERS = ("syncobs.h", "csv.h", "fmu.h")


def _code(path: Path) -> str:
    """A header without its comments and preprocessor lines (continued lines included)."""
    text = re.sub(r"/\*.*?\*/", " ", path.read_text(encoding="utf-8"), flags=re.S)
    return re.sub(r"^[ \t]*#(?:[^\n]*\\\n)*[^\n]*", " ", text, flags=re.M)


def _split(declaration: str) -> tuple[str, str]:
    """``"const double *x"`` → ``("const double *", "x")``; ``"fmi2Byte[]"`` → ``("fmi2Byte[]", "")``."""
    declaration = " ".join(declaration.split())
    match = re.fullmatch(r"(.*?[\s*])(\w+)\s*(\[\])?", declaration)
    if match is None or match.group(1).strip() in ("", "const"):
        return declaration, ""
    return " ".join(match.group(1).replace("*", " * ").split()) + ("[]" if match.group(3) else ""), match.group(2)


def _parameters(text: str) -> list[tuple[str, str]]:
    text = text.strip()
    return [] if text == "void" else [_split(p) for p in text.split(",")]


def header_prototypes() -> dict[str, tuple[str, list[tuple[str, str]]]]:
    """Every exported prototype of the headers: name → (return type, [(type, name)])."""
    out = {}
    for header in HEADERS:
        for ret, name, params in re.findall(r"\bSO(?:_CSV)?_API\s+([^;{}()]*?[\s*])(\w+)\s*\(([^)]*)\)\s*;",
                                            _code(NATIVE / header)):
            assert name not in out, f"{name} is declared twice"
            out[name] = (" ".join(ret.replace("*", " * ").split()), _parameters(params))
    return out


def fmi2_prototypes() -> dict[str, tuple[str, list[tuple[str, str]]]]:
    """The FMI 2.0 function types of fmi2FunctionTypes.h: fmi2X → (return type, [(type, name)])."""
    code = _code(NATIVE / "third_party" / "fmi2" / "fmi2FunctionTypes.h")
    return {name: (" ".join(ret.replace("*", " * ").split()), _parameters(params))
            for ret, name, params in re.findall(r"typedef\s+([\w\s*]+?[\s*])(fmi2\w+)TYPE\s*\(([^)]*)\)\s*;", code)}


_SCALARS = {"void": None, "int": c_int, "int32_t": c_int32, "int64_t": c_int64, "double": c_double,
            "size_t": c_size_t, "so_size": c_int, "fmi2Component": c_void_p, "fmi2FMUstate": c_void_p,
            "fmi2String": c_char_p, "fmi2Real": c_double, "fmi2Integer": c_int, "fmi2Boolean": c_int,
            "fmi2Status": c_int, "fmi2Type": c_int, "fmi2ValueReference": c_uint, "fmi2Byte": ctypes.c_char}
_POINTEES = {"double": POINTER(c_double), "int8_t": POINTER(c_int8), "int32_t": POINTER(c_int32),
             "int64_t": POINTER(c_int64), "size_t": POINTER(c_size_t), "char": c_char_p, "fmi2Byte": c_char_p,
             "void": c_void_p, "so_dims": POINTER(c_int32), "so_integrator": c_void_p, "so_adaptive": c_void_p,
             "so_chunk": c_void_p,
             "so_measurement": POINTER(declarations.Measurement),
             "fmi2CallbackFunctions": POINTER(declarations.fmi2CallbackFunctions)}


def ctype_of(c_type: str):
    """The ctypes type that passes a C type (``const`` dropped; an array parameter is a pointer)."""
    words = c_type.replace("[]", " * ").replace("const", " ").split()
    stars = words.count("*")
    base = " ".join(w for w in words if w != "*")
    if stars == 0:
        return _SCALARS[base]
    if stars == 1 and base in _POINTEES:
        return _POINTEES[base]
    inner = _SCALARS[base] if stars == 1 else ctype_of(base + " *" * (stars - 1))
    return POINTER(inner)


def exported_symbols() -> set[str]:
    from elftools.elf.elffile import ELFFile

    with open(native.lib()._name, "rb") as fh:
        dynsym = ELFFile(fh).get_section_by_name(".dynsym")
        return {s.name for s in dynsym.iter_symbols() if s.name and s["st_shndx"] != "SHN_UNDEF"}


def test_the_parser_reads_a_prototype_as_written():
    """The parser itself, on text written here: names, pointer types, arrays, void."""
    assert _parameters("void") == []
    assert _parameters("const double *x, int64_t N, const char **name, fmi2Byte[], const fmi2Real value[]") == [
        ("const double *", "x"), ("int64_t", "N"), ("const char * *", "name"), ("fmi2Byte[]", ""),
        ("const fmi2Real[]", "value")]
    assert ctype_of("const char * *") is POINTER(c_char_p)
    assert ctype_of("const fmi2ValueReference[]") is POINTER(c_uint)
    assert ctype_of("fmi2FMUstate *") is POINTER(c_void_p)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the ELF dynamic symbols of the host library")
def test_every_exported_core_function_has_one_header_prototype_and_one_declaration():
    headers = header_prototypes()
    exported = {s for s in exported_symbols() if s.startswith("so_")}
    declared = {n for n in declarations.DECLARATIONS if n.startswith("so_")}
    assert exported - set(headers) == set(), "exported without a prototype in " + ", ".join(HEADERS)
    assert set(headers) - exported == set(), "a prototype marked for export that the library does not export"
    assert exported ^ declared == set(), "the declarations of syncobs.native.declarations differ from the exports"


@pytest.mark.parametrize("name", sorted(header_prototypes()))
def test_a_declaration_has_the_prototype_of_the_header(name):
    ret, params = header_prototypes()[name]
    declaration = declarations.DECLARATIONS[name]
    assert [n for n, _ in declaration.parameters] == [n for _, n in params], "parameter names"
    assert [t for _, t in declaration.parameters] == [ctype_of(t) for t, _ in params], "parameter types"
    assert declaration.restype is ctype_of(ret), "return type"


@pytest.mark.parametrize("name", sorted(n for n in declarations.DECLARATIONS if n.startswith("fmi2")))
def test_an_fmi2_declaration_has_the_prototype_of_fmi2FunctionTypes(name):
    ret, params = fmi2_prototypes()[name]
    declaration = declarations.DECLARATIONS[name]
    assert len(declaration.parameters) == len(params)
    for (c_type, c_name), (py_name, ctype) in zip(params, declaration.parameters):
        assert c_name in ("", py_name), f"{name}: parameter {py_name} is {c_name} in the header"
        assert ctype is ctype_of(c_type), f"{name}: parameter {py_name} ({c_type})"
    assert declaration.restype is ctype_of(ret)


def test_the_measurement_struct_mirrors_csv_h():
    body = re.search(r"typedef struct\s*\{(.*?)\}\s*so_measurement;", _code(NATIVE / "csv.h"), re.S).group(1)
    fields = []
    for line in filter(None, (s.strip() for s in body.split(";"))):
        c_type, names = re.fullmatch(r"(\w+)\s+(.*)", line).groups()
        for item in names.split(","):
            stars, field = re.fullmatch(r"\s*(\**)\s*(\w+)\s*", item).groups()
            fields.append((field, ctype_of(c_type + " *" * len(stars))))
    assert declarations.Measurement._fields_ == fields


def test_every_declared_function_is_bound_with_its_types():
    """The library the callers get carries the declared types, with and without the GIL held."""
    for hold_gil in (False, True):
        library = native.lib(hold_gil)
        for declaration in declarations.DECLARATIONS.values():
            function = getattr(library, declaration.name)
            assert function.restype is declaration.restype
            assert list(function.argtypes) == [t for _, t in declaration.parameters]
    assert isinstance(native.lib(True), ctypes.PyDLL) and not isinstance(native.lib(False), ctypes.PyDLL)


# ---- the named constants: each looked up by name, checked against the header's lists ----

def _x_macro(name: str) -> str:
    """The body of ``#define name(X) ...`` in syncobs.h, continuation lines joined."""
    text = (NATIVE / "syncobs.h").read_text(encoding="utf-8")
    match = re.search(rf"^#define {name}\((?:Y, )?X\)((?:[^\n]*\\\n)*[^\n]*)", text, re.M)
    assert match, name
    return match.group(1).replace("\\\n", " ")


def _entries(name: str) -> list[list[str]]:
    """The X(...) entries of an X-macro list (and the Y(X, ...) rows of a table such as ``SO_MODEL_TABLE(Y, X)``),
    nested lists (``SO_STATE_CORE_FIELDS(X)``, ``SO_MODEL_TABLE(SO_FIELD_DOCUMENTED, X)``) expanded."""
    out = []
    for nested, args in re.findall(r"(\w+)\((?:\w+, )?X\)|(?:Y\(X, |X\()([^)]*)\)", _x_macro(name)):
        out += _entries(nested) if nested else [[a.strip() for a in args.split(",")]]
    return out


def test_every_block_is_looked_up_by_name_and_has_the_fields_of_its_list():
    dims = native.dims_array(3, 2, 2, 1)
    listed = _entries("SO_LAYOUTS")
    assert list(native.named("layout")) == [name for _, name, _ in listed]
    for _, name, fields in listed:
        layout = native.Layout(name, dims)
        assert list(layout.fields) == [entry[0] for entry in _entries(fields)], name
        offsets = [o for o, _ in layout.fields.values()]
        assert offsets == sorted(offsets) and layout.size == sum(n for _, n in layout.fields.values())


def test_the_modes_jumps_statuses_and_limit_are_the_headers():
    assert native.named("mode") == {name: i for i, (_, name) in enumerate(_entries("SO_MODES"))}
    assert native.named("jump") == {name: i for i, (_, name) in enumerate(_entries("SO_JUMPS"))}
    assert native.named("status") == {name: int(value) for _, name, value in _entries("SO_STATUSES")}
    limit = re.search(r"#define SO_STAMP_LATENCY_MAX (\d+)", (NATIVE / "syncobs.h").read_text()).group(1)
    assert native.named("limit") == {"stamp_latency_max": int(limit)}


def test_the_integrator_takes_its_jump_by_name_and_reports_the_metric_by_value():
    """The jump option set by name reaches the core, and the metric it reports comes back by name: K where K > 0,
    M where K is singular (the fallback of constants.c), none for none."""
    from syncobs.mechanics import MoreauJean
    from syncobs.model import VibroImpactSystem, paper_2dof

    free = VibroImpactSystem(M=np.eye(1), C=np.zeros((1, 1)), K=np.zeros((1, 1)), B=np.ones((1, 1)),
                             W=np.ones((1, 1)), w=np.zeros(1), restitution=np.array([0.5]), W_T=np.zeros((1, 0)),
                             mu=np.zeros(0), lambda_N=np.zeros(0))
    cases = ((paper_2dof(), "K", "K"), (free, "K", "M"), (paper_2dof(), "M", "M"), (paper_2dof(), "none", "none"))
    for system, jump, metric in cases:
        for mode in native.named("mode"):
            assert MoreauJean(system, 1e-4, mode=mode, jump=jump).jump_metric == metric, (jump, mode)


def test_an_unknown_name_is_refused_naming_the_known_ones():
    dims = native.dims_array(1, 1, 1, 0)
    with pytest.raises(NativeNameError, match=r"no block 'modle' \(it has model, options, "):
        native.Layout("modle", dims)
    with pytest.raises(NativeNameError, match=r"no constants 'modes' \(it has layout, mode, "):
        native.named("modes")


def test_no_python_file_restates_a_prototype_or_a_layout_id():
    """ctypes types are set in declarations.py only, and nothing addresses a block or a mode by number."""
    root = NATIVE.parent
    for path in root.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        where = path.relative_to(root)
        if path != NATIVE / "declarations.py":
            assert not re.search(r"\.(argtypes|restype)\b", text), where
        assert not re.search(r"Layout\(\s*\d|LAYOUT_[A-Z]+\s*=|MODE\s*=\s*\{|JUMP\s*=\s*\{", text), where
