"""The one builder of generated C for the parity harnesses, evaluation and benchmarks.

Two ways in (codegen.md §3.1): cffi API out-of-line mode (``build_cffi``: the compiler checks the
cdef against the real prototypes; fastest calls) and ABI mode on the shipped .c alone
(``compile_shared`` + ``dlopen``: what firmware links). Builds are named by a hash of everything
that goes into them and kept in one cache directory, because a loaded extension cannot be
replaced; a finished build is therefore always the right one. The C that cffi compiles around
the sources comes from templates/verify/cffi_source.c.j2; cdefs come from the generated headers
(``cdef_of``) or from templates/verify/.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

from ..emit.env import FLAGS_PARITY, render
from ..errors import InputError

# The strict warnings generated C is held to (gcc and clang), on top of the parity flags.
WARN_FLAGS = ("-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wdouble-promotion", "-Wshadow",
              "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wvla")
_LOADED: dict[str, tuple[Any, Path]] = {}


def digest(*parts: bytes | str) -> str:
    """16 hex digits of the SHA-256 of the parts (the name of a build)."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode() if isinstance(p, str) else p)
        h.update(b"\0")
    return h.hexdigest()[:16]


def build_cache() -> Path:
    """Where content-hashed builds live ($TRAVKAN_BUILD_CACHE, else <tmp>/travkan-codegen-builds-UID).

    A library found there is loaded without a rebuild, so the folder must be one that only this
    user can write: anyone else who could plant a file under a predictable name would run code."""
    default = Path(tempfile.gettempdir()) / f"travkan-codegen-builds-{os.getuid()}"
    root = Path(os.environ.get("TRAVKAN_BUILD_CACHE") or default)
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = root.lstat()
    except OSError as exc:
        raise InputError(f"build cache {root}: cannot create it ({exc.strerror}); set TRAVKAN_BUILD_CACHE") from None
    if root.is_symlink() or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise InputError(f"build cache {root}: not a folder that only you can write (a planted library there would "
                         "run); set TRAVKAN_BUILD_CACHE to one")
    return root


def stage_sources(texts: dict[str, str]) -> Path:
    """Write emitted {file name: text} into a content-named directory of the cache (idempotent)."""
    out = build_cache() / f"src_{digest(*(part for item in sorted(texts.items()) for part in item))}"
    if not out.is_dir():
        tmp = Path(tempfile.mkdtemp(prefix=out.name + "_", dir=out.parent))
        for fname, text in texts.items():
            (tmp / fname).write_text(text)
        try:
            os.replace(tmp, out)
        except OSError:  # a concurrent stage of the same content won
            shutil.rmtree(tmp, ignore_errors=True)
    return out


def cdef_of(header: str, name: str, selftest: bool = False, also: Sequence[str] = ()) -> str:
    """The cffi-parsable block a generated NAME.h carries between its CDEF markers (plus, with
    ``selftest``, the NAME_selftest prototype the header declares under NAME_WITH_SELFTEST, and the
    one-line prototypes of the functions NAME_<f> for f in ``also``, declared under other macros)."""
    P = name.upper()
    m = re.search(rf"/\* {P}_CDEF_BEGIN[^\n]*\*/\n(.*?)/\* {P}_CDEF_END \*/", header, re.S)
    if not m:
        raise ValueError(f"{name}.h has no {P}_CDEF_BEGIN/END block")
    out = m.group(1)
    for fn in (["selftest"] if selftest else []) + list(also):
        proto = re.search(rf"^int {name}_{fn}\([^)]*\);$", header, re.M)
        if not proto:
            raise ValueError(f"{name}.h declares no {name}_{fn}")
        out += proto.group(0) + "\n"
    return out


def build_cffi(c_files: Sequence[str | Path], headers: Sequence[str | Path], cdef: str, *,
               flags: Sequence[str] = FLAGS_PARITY, tag: str = "m", features: str | None = None,
               models: Sequence[str] = (), include_dirs: Sequence[str | Path] = ()) -> tuple[Any, Any, Path]:
    """cffi API (out-of-line) build of generated sources -> (ffi, lib, .so path).

    ``headers`` are included by the wrapper cffi compiles (templates/verify/cffi_source.c.j2),
    ``features`` names a feature extractor whose workspace macros get callable functions,
    ``models`` are batch functions compiled among the sources that cdef declares, and
    ``include_dirs`` are further folders of headers the sources include (a peer's runtime). Cached
    per content hash of sources, headers (those of ``include_dirs`` too), cdef, flags and cffi
    version, in-process and on disk, so fixtures can call it freely."""
    import cffi

    c_files = [Path(c).resolve() for c in c_files]  # cffi compiles in its own tmpdir
    headers = [Path(h).resolve() for h in headers]
    extra_dirs = [Path(d).resolve() for d in include_dirs]
    included = [h.read_bytes() for d in extra_dirs for h in sorted(d.glob("*.h"))]
    source = render("verify/cffi_source.c.j2", headers=[h.name for h in headers], features=features,
                    models=list(models))
    modname = f"_tk_{tag}_" + digest(*(c.read_bytes() for c in c_files), *(h.read_bytes() for h in headers),
                                     *included, source, cdef, " ".join(flags), cffi.__version__)
    if modname not in _LOADED:
        so = build_cache() / f"{modname}{importlib.machinery.EXTENSION_SUFFIXES[0]}"
        if not so.is_file():
            ffi = cffi.FFI()
            ffi.cdef(cdef)
            ffi.set_source(modname, source, sources=[str(c) for c in c_files],
                           include_dirs=[*sorted({str(h.parent) for h in headers}), *map(str, extra_dirs)],
                           extra_compile_args=list(flags),
                           libraries=["m"])
            tmp = Path(tempfile.mkdtemp(prefix=modname + "_"))
            try:
                built = ffi.compile(tmpdir=str(tmp), verbose=False)
                os.replace(built, so)  # atomic: a concurrent build of the same hash yields the same file
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        spec = importlib.util.spec_from_file_location(modname, so)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[modname] = module
        _LOADED[modname] = (module, so)
    module, so = _LOADED[modname]
    return module.ffi, module.lib, so


def compile_object(c_path: str | Path, out: str | Path, flags: Sequence[str] = FLAGS_PARITY, cc: str = "cc",
                   extra: Sequence[str] = ()) -> None:
    """``cc flags extra -c c_path -o out`` with the .c's folder on the include path; RuntimeError with
    the compiler's message on failure."""
    c_path = Path(c_path)
    cmd = [cc, *flags, *extra, "-I", str(c_path.parent), "-c", "-o", str(out), str(c_path)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")


def compile_shared(c_path: str | Path, name: str, flags: Sequence[str] = FLAGS_PARITY, cc: str = "gcc") -> Path:
    """Build the shipped .c alone into a hash-named shared library (never overwrite a loaded one)."""
    c_path = Path(c_path)
    out = build_cache() / f"lib{name}-{digest(c_path.read_bytes(), ' '.join(flags), cc)}.so"
    if out.is_file():
        return out
    tmp = Path(tempfile.mkdtemp(prefix=f"tk_abi_{name}_"))
    try:
        obj = tmp / f"{name}.o"
        compile_object(c_path, obj, flags, cc, ["-fPIC"])
        built = tmp / out.name
        res = subprocess.run([cc, "-shared", "-o", str(built), str(obj), "-lm"], capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{cc} -shared {obj} failed:\n{res.stderr}")
        os.replace(built, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def dlopen(so_path: str | Path, cdef: str) -> tuple[Any, Any]:
    """ABI mode: (ffi, lib) of a shared library with the given cdef."""
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(cdef)
    return ffi, ffi.dlopen(str(so_path))


def exported_symbols(so_path: str | Path) -> list[str]:
    """Defined dynamic symbols of a shared library (nm -D --defined-only)."""
    res = subprocess.run(["nm", "-D", "--defined-only", str(so_path)], capture_output=True, text=True, check=True)
    return sorted(line.split()[-1] for line in res.stdout.splitlines() if line.strip())


def compiler_version(cc: str = "cc") -> str:
    """First line of ``cc --version`` ("unknown" when there is none): benchmark provenance."""
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
    except (OSError, subprocess.CalledProcessError, IndexError):
        return "unknown"


def require_compiler() -> None:
    if compiler_version("gcc") == "unknown":
        raise InputError("gcc: not found; parity checks need a C compiler")
