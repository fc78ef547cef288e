"""Self-contained FMUs: a built FMU with its own Python runtime inside.

:func:`make_self_contained` turns an FMU written by :func:`fmus.build.build_fmus`
into one that runs on a machine without Python.  It adds, under
``resources/python/`` (the runtime's home):

``lib/libpython3.X.so.1.0``  the building interpreter's shared libpython (stripped
                             of its symbol tables when ``strip`` is there)
``lib/python3X.zip``         the standard-library modules the FMU's code imports,
                             compiled, uncompressed inside (zipimport then needs
                             no zlib; the ``.fmu`` compresses them)
``lib/python3.X/lib-dynload/`` the standard library's extension modules among them
                             (only those that need nothing beyond the C library)
``site-packages/``           the third-party packages of the FMU's ``requires``

(with ``platforms`` naming ``win64`` also the Windows binary and runtime: see
:mod:`fmus.runtime_windows`)

and rewrites ``resources/rendezvous_runtime.cfg`` with paths relative to
``resources/`` and ``self_contained=1``: the binary then loads that libpython and
no other, with an isolated configuration (see ``native/python_runtime.c``).  The
model description says ``needsExecutionTool="false"``, and the licences of what is
bundled are in ``documentation/`` (FMI 3.0: ``documentation/licenses/``).

Which standard-library modules an FMU needs is found by :mod:`modulefinder` from
every Python file in the FMU's resources, with the modules the interpreter imports
at its own start-up.
"""

from __future__ import annotations

import functools
import importlib.util
import modulefinder
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Iterable, List, Tuple

from fmus import binary as fmu_binary, downloads, runtime_windows, scratch, source_listing
from fmus.build import FMU_SPECS, BuildError, file_mode
from fmus.fmi_bridge import PLACEHOLDERS as PLACEHOLDER_FOLDER

#: The runtime's home inside ``resources/``.
HOME = "python"
VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
LIBRARY = f"{HOME}/lib/libpython{VERSION}.so.1.0"
STDLIB_ZIP = f"{HOME}/lib/python{sys.version_info.major}{sys.version_info.minor}.zip"
DYNLOAD = f"{HOME}/lib/python{VERSION}/lib-dynload"
SITE = f"{HOME}/lib/python{VERSION}/site-packages"   # the interpreter's own: site finds it
#: Placeholder modules for packages the bundled ones import and the FMU does not use
#: (beside site-packages, never on a path: the bridge puts one in place only for the
#: import of the FMU's packages, and only when the Python has no such package).
PLACEHOLDER_DIR = f"{HOME}/lib/python{VERSION}/{PLACEHOLDER_FOLDER}"
#: Shared libraries an extension module may need: the C library's own and zlib's
#: (in the base system of every glibc distribution).  An extension module that needs
#: another (OpenSSL, libffi, ...) is not bundled: the modules that import one fall
#: back without it (hashlib) or are not used by the FMUs.
SYSTEM_LIBRARIES = ("libc.so", "libm.so", "libpthread.so", "libdl.so", "libutil.so",
                    "librt.so", "ld-linux", "libz.so.1")
#: Shared libraries bundled with the extension modules that need them (in
#: ``lib/``; the binary loads them before the interpreter, so that the modules find
#: them by name): libffi, for ctypes.
BUNDLED_LIBRARIES = ("libffi.so",)
#: Standard-library parts never bundled (imported only by code paths an FMU does not
#: take: interactive use, tests, GUIs, the package installer).
EXCLUDED = ("test", "tkinter", "idlelib", "turtledemo", "ensurepip", "lib2to3", "pydoc",
            "pydoc_data", "unittest", "distutils", "venv", "__main__", "_pyrepl")


class BundleError(BuildError):
    """A self-contained FMU cannot be made (message says why and what to do)."""


#: The platforms a self-contained FMU can carry; the first is this machine's own and
#: is always there.
PLATFORMS = ("linux64", "win64")


def check_platforms(platforms: Iterable[str]) -> tuple:
    """``platforms`` as a tuple, checked: known names, this machine's among them."""
    platforms = tuple(dict.fromkeys(p.strip() for p in platforms if p.strip()))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown or PLATFORMS[0] not in platforms:
        raise BundleError(f"platforms: {', '.join(platforms) or 'none'} given; allowed: "
                          f"{', '.join(PLATFORMS)}, with {PLATFORMS[0]} (the binary built "
                          f"on this machine) always among them")
    return platforms


def _stdlib_dirs() -> Tuple[Path, Path]:
    stdlib = Path(sysconfig.get_paths()["stdlib"])
    return stdlib, stdlib / "lib-dynload"


@functools.lru_cache(maxsize=None)
def _startup_modules() -> tuple:
    """Modules an isolated interpreter of this Python imports before any code runs."""
    out = subprocess.run([sys.executable, "-I", "-c",
                          "import sys; print('\\n'.join(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True).stdout
    return tuple(m for m in out.split() if m != "__main__")



def needed_modules(resources_dirs: List[Path], extra: Iterable[str] = (),
                   extra_dirs: Iterable[Path] = ()) -> List[Tuple[str, Path]]:
    """(module name, file) of every standard-library module (source or extension)
    that the Python files under the FMUs' ``resources_dirs`` import, directly or
    not, with the interpreter's start-up modules, ``runpy`` (the binary loads its
    bridge with it) and ``extra`` (third-party packages, found in ``extra_dirs``).
    (The FMUs of one build share their common
    modules file for file, so one search serves them all.)"""
    stdlib, dynload = _stdlib_dirs()
    dirs = [Path(d) for d in resources_dirs]
    finder = modulefinder.ModuleFinder(
        path=[*map(str, dirs), str(stdlib), str(dynload), *map(str, extra_dirs)],
        excludes=list(EXCLUDED))
    names = [*_startup_modules(), "runpy", "encodings.utf_8", "encodings.latin_1",
             "encodings.ascii", *extra]
    for resources in dirs:
        for path in sorted(resources.rglob("*.py")):
            parts = path.relative_to(resources).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    for name in dict.fromkeys(names):
        try:
            finder.import_hook(name)
        except ImportError:
            pass    # a built-in module, or one that imports what no FMU runs
    found = []
    for name, module in finder.modules.items():
        file = getattr(module, "__file__", None)
        if file and Path(file).resolve().is_relative_to(stdlib.resolve()) \
                and "site-packages" not in Path(file).parts:
            found.append((name, Path(file)))
    return sorted(found)


def _needed(path: Path):
    """The shared libraries ``path`` needs beyond the system's: {soname: file}, or
    None when one of them is neither the system's nor one of BUNDLED_LIBRARIES."""
    proc = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True)
    if proc.returncode != 0:
        return None
    needed = [line.split("[", 1)[1].rstrip("]") for line in proc.stdout.splitlines()
              if "(NEEDED)" in line]
    extra = [n for n in needed if not n.startswith(SYSTEM_LIBRARIES)]
    if not all(n.startswith(BUNDLED_LIBRARIES) for n in extra):
        return None
    found = {}
    if extra:
        ldd = subprocess.run(["ldd", str(path)], capture_output=True, text=True).stdout
        for line in ldd.splitlines():
            name, _, rest = line.strip().partition(" => ")
            if name in extra and rest.startswith("/"):
                found[name] = Path(rest.split()[0])
    return found if len(found) == len(extra) else None


def _compiled(source: Path) -> bytes:
    """``source`` compiled as an unchecked hash-based .pyc (reproducible: no time)."""
    from importlib import _bootstrap_external
    data = source.read_bytes()
    code = compile(data, str(source.name), "exec", dont_inherit=True)
    return _bootstrap_external._code_to_hash_pyc(
        code, importlib.util.source_hash(data), checked=False)


def _libpython() -> Path:
    lib = fmu_binary.python_library()
    if not lib:
        raise BundleError(
            f"a self-contained FMU bundles the building Python's shared libpython, and "
            f"{sys.executable} (Python {VERSION}) has none: build with a CPython "
            f"configured with --enable-shared (Debian: the libpython{VERSION} package; "
            f"pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared)")
    return Path(lib)


def _copy_stripped(src: Path, dest: Path) -> None:
    """``src`` copied to ``dest`` without its symbol tables (``strip``, when the
    machine has it; the dynamic symbols stay)."""
    shutil.copy2(src, dest)
    strip = shutil.which("strip")
    if strip:
        subprocess.run([strip, "--strip-unneeded", str(dest)], check=True,
                       capture_output=True)


def _licence_folder(fmi: int) -> str:
    return "documentation/licenses" if fmi == 3 else "documentation"


def _licences(fmi: int) -> List[Tuple[str, bytes]]:
    folder = _licence_folder(fmi)
    stdlib, _ = _stdlib_dirs()
    text = (stdlib / "LICENSE.txt").read_bytes()
    return [(f"{folder}/python-LICENSE.txt", text)]


def _runtime_config(guid: str, module: str, packages: bool = False,
                    preload: Iterable[str] = ()) -> str:
    return "\n".join([
        "# Read by the FMU's binary at instantiation; written by 'rendezvous build",
        "# --self-contained'.  Paths are relative to this folder (resources/): the FMU",
        "# runs the Python bundled here and no other.",
        f"guid={guid}",
        f"module={module}",
        "self_contained=1",
        f"python_library={LIBRARY}",
        f"python_version={VERSION}",
        *([f"site={SITE}"] if packages else []),
        *(f"preload={HOME}/lib/{soname}" for soname in preload),
    ]) + "\n"


def _read_config(text: str) -> dict:
    values = {}
    for line in text.splitlines():
        if line and not line.startswith("#") and "=" in line:
            key, value = line.split("=", 1)
            values.setdefault(key, value)
    return values


def _jsbsim_data(root: Path) -> set:
    """The files of jsbsim's data folders that the project's aircraft need: their own
    folders, and the engines, thrusters and systems their definitions name."""
    from plant_models.jsbsim_aircraft import MODEL_CODES

    keep = set()
    for model in MODEL_CODES.values():
        folder = root / "aircraft" / model
        for f in folder.rglob("*"):
            if f.is_file():
                keep.add(f.relative_to(root))
            if f.suffix == ".xml":
                for element in ET.parse(f).iter():
                    name = element.get("file")
                    for sub in ("engine", "systems"):
                        if name and (root / sub / f"{name}.xml").is_file():
                            keep.add(Path(sub) / f"{name}.xml")
    return keep


#: Per third-party package: (its data folders, the function that says which of their
#: files an FMU needs).  Files outside the data folders are bundled whole.
PACKAGE_DATA = {"jsbsim": (("aircraft", "engine", "systems", "scripts"), _jsbsim_data)}
#: Per third-party package: the packages it imports that a self-contained FMU
#: replaces by a placeholder module (see the module's text for why).
PLACEHOLDERS = {"jsbsim": {"numpy": Path(__file__).resolve().parent / "numpy_placeholder.py"}}


def _keeps_data(package: str, rel: Path) -> bool:
    """Whether the file ``rel`` (inside the package folder) of ``package`` is one a
    self-contained FMU carries (:data:`PACKAGE_DATA`)."""
    data, select = PACKAGE_DATA.get(package, ((), None))
    if not rel.parts or rel.parts[0] not in data:
        return True
    return rel in _kept_data(package)


@functools.lru_cache(maxsize=None)
def _kept_data(package: str) -> frozenset:
    data, select = PACKAGE_DATA.get(package, ((), None))
    spec = importlib.util.find_spec(package)
    return frozenset(select(Path(spec.origin).parent)) if select and spec else frozenset()


def host_minors() -> Tuple[int, ...]:
    """The CPython 3 minor versions the FMU binary runs on (the table of
    ``native/python_config_layout.h``): a self-contained FMU carries its packages'
    extension modules for each, so that a Python host of any of them can run it."""
    header = (Path(__file__).resolve().parent / "native" / "python_config_layout.h").read_text()
    return tuple(int(m) for m in re.findall(r"^\s*\{(\d+), \d+, \d+, \d+\},", header, re.M))


def _extension_suffix(minor: int) -> str:
    """The file-name suffix of CPython 3.<minor>'s own extension modules on this
    platform (``.cpython-312-x86_64-linux-gnu.so``): each interpreter imports only
    the file of its own version."""
    here = sysconfig.get_config_var("EXT_SUFFIX")
    return here.replace(f"-{sys.version_info.major}{sys.version_info.minor}-",
                        f"-{sys.version_info.major}{minor}-", 1)


def _extension_stem(rel: Path):
    """The module name of an extension module's file (``_jsbsim`` of ``_jsbsim.so`` or
    ``_jsbsim.cpython-311-x86_64-linux-gnu.so``), None for any other file."""
    if rel.suffix != ".so":
        return None
    stem, _, tag = rel.name[:-3].partition(".")
    return stem if not tag or rel.name.endswith(sysconfig.get_config_var("EXT_SUFFIX")) else None


#: SHA-256 of the wheels whose extension modules a self-contained FMU carries for the
#: other Python versions: (package, version, minor) -> digest.  A downloaded wheel
#: that differs is refused; one of a version not listed here is pinned by the digest
#: of its first download (kept beside it in the cache).
WHEEL_SHA256 = {
    ("jsbsim", "1.3.3", 10): "3e01c55e3137b3c81240cd1722ef5bd50a2d2ee808762992242c06b63053457b",
    ("jsbsim", "1.3.3", 11): "23fba8e4b2a5d83c10d5e9539305d78717ca90c562d41a7983569828fd9acb8e",
    ("jsbsim", "1.3.3", 12): "24a5df2fa606baabe16bf2b4faf12aeac41153c8226cb7d70e1e7950a2616dbb",
    ("jsbsim", "1.3.3", 13): "3a933792b350f2c2e75783ea746daa026dd59a160101682fdd32654faa7a5a6f",
}


def wheel_for(package: str, version: str, minor: int) -> Path:
    """The wheel of ``package`` ``version`` for CPython 3.<minor> on this platform (the
    platform tags of the installed wheel), from the build's cache folder
    (:func:`fmus.binary.cache_dir`) or downloaded into it with pip; its digest checked (:data:`WHEEL_SHA256`).  Raises BundleError."""
    from importlib import metadata

    folder = fmu_binary.cache_dir() / "wheels"
    folder.mkdir(parents=True, exist_ok=True)
    pattern = f"{package}-{version}-cp3{minor}-cp3{minor}-*.whl"
    found = sorted(folder.glob(pattern))
    if not found:
        tags = [line.split(":", 1)[1].strip() for line in
                (metadata.distribution(package).read_text("WHEEL") or "").splitlines()
                if line.startswith("Tag:")]
        platforms = sorted({t.split("-", 2)[2] for t in tags if t.count("-") == 2})
        got, last = downloads.pip_download(
            ["--only-binary=:all:", "--python-version", f"3.{minor}",
             "--implementation", "cp", "--abi", f"cp3{minor}",
             *(a for p in platforms for a in ("--platform", p)), f"{package}=={version}"],
            folder, pattern)
        if got is None:
            raise BundleError(
                f"a self-contained FMU carries {package} for every Python it can run "
                f"in (3.{min(host_minors())} to 3.{max(host_minors())}), and pip could "
                f"not download {package} {version} for Python 3.{minor} "
                f"({last or 'no wheel'}): the build needs the package index (PyPI) once; "
                f"the wheels are then kept in {folder}")
        found = [got]
    wheel = found[0]
    digest = downloads.sha256(wheel)
    pinned = WHEEL_SHA256.get((package, version, minor))
    record = wheel.with_name(wheel.name + ".sha256")
    if pinned is None:
        if not record.is_file():
            record.write_text(digest + "\n")
        pinned = record.read_text().strip()
    if digest != pinned:
        raise BundleError(f"{wheel}: its SHA-256 is {digest}, not the pinned {pinned}: "
                          f"delete it and build again (it is downloaded anew)")
    return wheel


def _extension_from_wheel(wheel: Path, members: List[str]) -> Path:
    """The first of the files ``members`` that ``wheel`` has, unpacked once beside it
    in the cache."""
    with zipfile.ZipFile(wheel) as z:
        member = next((m for m in members if m in z.namelist()), None)
        if member is None:
            raise BundleError(f"{wheel} has none of {', '.join(members)} (another layout "
                              f"than the installed package's)")
        target = wheel.with_name(f"{wheel.name}.files") / member
        data = None if target.is_file() else z.read(member)
    if data is not None:
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = scratch.partial_file(target)
        partial.write_bytes(data)
        os.replace(partial, target)
    return target


def package_files(package: str) -> List[Tuple[Path, Path]]:
    """(file, path under site-packages/) of the installed package ``package`` as a
    self-contained FMU bundles it: its extension modules once per Python version of
    :func:`host_minors` (the other versions' from the same release's wheels, see
    :func:`wheel_for`), each under its version's file name.  Raises BundleError if it
    is not installed or a wheel cannot be had."""
    from importlib import metadata

    spec = importlib.util.find_spec(package)
    if spec is None or not spec.origin:
        raise BundleError(f"a self-contained FMU bundles the package {package!r}, which "
                          f"this Python ({sys.executable}) lacks: install {package} "
                          f"(pip install {package})")
    root = Path(spec.origin).parent
    data, select = PACKAGE_DATA.get(package, ((), None))
    keep = select(root) if select else set()
    out = []
    for f in sorted(root.rglob("*")):
        rel = f.relative_to(root)
        if not f.is_file() or "__pycache__" in rel.parts or f.suffix in (".pyc", ".pyi"):
            continue
        if rel.parts[0] in data and rel not in keep:
            continue
        stem = _extension_stem(rel)
        if stem is None:
            out.append((f, Path(package) / rel))
            continue
        version = metadata.version(package)
        for minor in host_minors():
            name = rel.with_name(stem + _extension_suffix(minor))
            if minor == sys.version_info.minor:
                out.append((f, Path(package) / name))
            else:
                wheel = wheel_for(package, version, minor)
                members = [(Path(package) / r).as_posix()
                           for r in (rel.with_name(stem + ".so"), name)]
                out.append((_extension_from_wheel(wheel, members), Path(package) / name))
    return out


class Runtime:
    """What every self-contained FMU of one build carries, made once: the stripped
    libpython, the zipped standard-library subset, the extension modules."""

    def __init__(self, folder: Path, resources_dirs: List[Path], packages: Iterable[str] = (),
                 platforms: Iterable[str] = PLATFORMS[:1]):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.packages = {p: package_files(p) for p in packages}
        roots = {files[0][0].parents[len(files[0][1].parts) - 1] for files in
                 self.packages.values() if files}
        modules = needed_modules(resources_dirs, list(self.packages), sorted(roots))
        self.windows = None
        if "win64" in check_platforms(platforms):
            try:
                self.windows = runtime_windows.WindowsRuntime(
                    [name for name, _ in modules], list(self.packages), _keeps_data)
            except runtime_windows.WindowsPartError as exc:
                raise BundleError(str(exc)) from None
        self.library = self.folder / "libpython"
        _copy_stripped(_libpython(), self.library)
        stdlib, dynload = _stdlib_dirs()
        self.stdlib_zip = self.folder / "stdlib.zip"
        self.extensions: List[Path] = []
        self.libraries: dict = {}       # soname -> the copy bundled in lib/
        with zipfile.ZipFile(self.stdlib_zip, "w", compression=zipfile.ZIP_STORED) as z:
            for _name, file in modules:
                if file.suffix == ".py":
                    z.writestr(str(file.relative_to(stdlib).with_suffix(".pyc")),
                               _compiled(file))
                elif file.parent == dynload and _needed(file) is not None:
                    target = self.folder / file.name
                    _copy_stripped(file, target)
                    self.extensions.append(target)
                    for soname, lib in _needed(file).items():
                        if soname not in self.libraries:
                            self.libraries[soname] = self.folder / soname
                            _copy_stripped(lib, self.libraries[soname])

    def write(self, src: Path, dst: Path) -> Path:
        """Write ``dst``: the FMU ``src`` with this runtime.  Raises BundleError."""
        src, dst = Path(src), Path(dst)
        with zipfile.ZipFile(src) as zin:
            cfg = _read_config(zin.read(f"resources/{fmu_binary.RUNTIME_CONFIG}").decode())
            xml = zin.read("modelDescription.xml")
            fmi = 3 if b'fmiVersion="3.' in xml else 2
            if b'needsExecutionTool="true"' not in xml:
                raise BundleError(f"{src}: its model description does not say "
                                  f'needsExecutionTool="true" (not an FMU of this build)')
            xml = xml.replace(b'needsExecutionTool="true"', b'needsExecutionTool="false"', 1)
            xml = source_listing.without_fmi2_listing(xml)   # no sources/ (see below)
            sources = tuple((n[len("sources/"):], zin.read(n)) for n in sorted(zin.namelist())
                            if n.startswith("sources/") and n.endswith((".c", ".h")))
            model_id = ET.fromstring(xml).find("CoSimulation").get("modelIdentifier")
            linux_binary = next((n for n in zin.namelist() if n.startswith("binaries/")
                                 and n.endswith(f"/{model_id}.so")), None)
            partial = scratch.partial_file(dst)
            try:
                with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zout:
                    zout.writestr("modelDescription.xml", xml)
                    for info in zin.infolist():
                        if info.filename in ("modelDescription.xml",
                                             f"resources/{fmu_binary.RUNTIME_CONFIG}") \
                                or info.is_dir() or info.filename.startswith("sources/"):
                            continue    # sources/: the binary is this platform's only
                        zout.writestr(info.filename, zin.read(info),
                                      compress_type=zipfile.ZIP_DEFLATED)
                    requires = _requires(cfg["module"])
                    config = _runtime_config(cfg["guid"], cfg["module"], bool(requires),
                                             sorted(self.libraries))
                    if self.windows is not None:
                        try:
                            if linux_binary is None:
                                raise runtime_windows.WindowsPartError("it has no Linux binary")
                            exports = runtime_windows.exported_names(zin.read(linux_binary))
                            config += self.windows.write(
                                zout, model_id, fmi, sources, exports, requires, PLACEHOLDERS,
                                PLACEHOLDER_FOLDER, _licence_folder(fmi))
                        except runtime_windows.WindowsPartError as exc:
                            raise BundleError(f"{src}: {exc}") from None
                    zout.writestr(f"resources/{fmu_binary.RUNTIME_CONFIG}", config)
                    for package in requires:
                        for name, source in PLACEHOLDERS.get(package, {}).items():
                            zout.write(source, f"resources/{PLACEHOLDER_DIR}/{name}/__init__.py")
                        for file, rel in self._package(package):
                            zout.write(file, f"resources/{SITE}/{rel}")
                            if file.name.endswith("LICENSE.txt") and len(rel.parts) == 2:
                                zout.write(file, f"{_licence_folder(fmi)}/{package}-{file.name}")
                    zout.write(self.library, f"resources/{LIBRARY}")
                    zout.write(self.stdlib_zip, f"resources/{STDLIB_ZIP}")
                    for soname, lib in self.libraries.items():
                        zout.write(lib, f"resources/{HOME}/lib/{soname}")
                    for ext in self.extensions:
                        zout.write(ext, f"resources/{DYNLOAD}/{ext.name}")
                    for name, data in _licences(fmi):
                        zout.writestr(name, data)
                os.chmod(partial, file_mode())
                os.replace(partial, dst)
            except BaseException:
                partial.unlink(missing_ok=True)
                raise
        return dst


    def _package(self, package: str):
        if package not in self.packages:
            raise BundleError(f"the runtime was made without the package {package!r}")
        return self.packages[package]


def _requires(module: str) -> tuple:
    """The third-party packages the FMU whose script is ``module`` imports."""
    for spec in FMU_SPECS:
        if spec.module == module:
            return spec.requires
    return ()


def make_self_contained_all(pairs, platforms: Iterable[str] = PLATFORMS[:1]) -> List[Path]:
    """Write each (src, dst) of ``pairs``: FMUs built by this project, made
    self-contained with one runtime for all (the standard-library modules any of
    them needs), carrying the binaries and runtimes of ``platforms`` (of
    :data:`PLATFORMS`).  Returns the written paths.  Raises :class:`BundleError`."""
    platforms = check_platforms(platforms)
    pairs = [(Path(a), Path(b)) for a, b in pairs]
    with tempfile.TemporaryDirectory() as tmp:
        dirs = []
        for k, (src, _) in enumerate(pairs):
            res = Path(tmp) / f"fmu{k}"
            with zipfile.ZipFile(src) as z:
                for name in z.namelist():
                    if name.startswith("resources/") and name.endswith(".py"):
                        target = res / name
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(z.read(name))
            dirs.append(res / "resources")
        packages = set()
        for src, _ in pairs:
            with zipfile.ZipFile(src) as z:
                cfg = _read_config(z.read(f"resources/{fmu_binary.RUNTIME_CONFIG}").decode())
            packages.update(_requires(cfg["module"]))
        runtime = Runtime(Path(tmp) / "runtime", dirs, sorted(packages),
                          platforms) if pairs else None
        return [runtime.write(src, dst) for src, dst in pairs]


def make_self_contained(src: Path, dst: Path, platforms: Iterable[str] = PLATFORMS[:1]) -> Path:
    """Write ``dst``: the FMU ``src`` (built by this project) with its own Python
    runtime (per platform of ``platforms``).  Raises :class:`BundleError`."""
    return make_self_contained_all([(src, dst)], platforms)[0]
