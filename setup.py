"""The optional C part: the control step (repro/control/_native.c). Everything else is in pyproject.toml.

An in-place build (what `pip install -e` runs) also compiles repro's modules to bytecode beside their
sources, as pip does for every package it installs as files (it skips an editable install's, whose
sources stay in the work tree). A `repro` process then reads the bytecode instead of compiling ~370 kB
of source (~0.1 s here), also where PYTHONDONTWRITEBYTECODE=1 keeps Python from writing it. The files are
checked against their source's hash at import: a source changed since (an edit, a checkout) is compiled
again, in memory only where that variable is set, until the next in-place build
(`python setup.py build_ext --inplace` or the install) writes it. __pycache__ is in .gitignore.

`optional=True`: without a C compiler the install still succeeds and runs use the Python references
(`repro bench` and the run summaries say which control step ran; the test suite fails, as the README
promises the extension). The header the C source includes (the parameter struct, its parser, the shared
constants) is generated from repro/native_table.py, and the build carries the hash of what it
was built from (native_table.source_hash), so that a stale build is refused at import.
"""

import importlib.util
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent
TABLE_FILE = ROOT / "repro" / "native_table.py"


def _table():
    """repro/native_table.py, loaded by path: the build environment has no numpy to import repro with."""
    spec = importlib.util.spec_from_file_location("_repro_native_table", TABLE_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class StrictBuildExt(build_ext):
    def build_extensions(self) -> None:
        table = _table()
        args = table.STRICT_FP.get(self.compiler.compiler_type, table.STRICT_FP["unix"])
        generated = table.write_header(Path(self.build_temp) / "repro_native_generated")
        for ext in self.extensions:
            ext.extra_compile_args = args
            ext.include_dirs.append(str(generated.parent))
            ext.define_macros.append(("NATIVE_SOURCE_HASH", f'"{table.source_hash()}"'))
        super().build_extensions()

    def run(self) -> None:
        super().run()
        if self.inplace:
            _compile_package()


def _compile_package() -> None:
    import compileall
    import py_compile

    if not compileall.compile_dir(str(ROOT / "repro"), quiet=1,
                                  invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH):  # fmt: skip
        raise SystemExit("repro: a module did not compile (its error is above)")


setup(
    ext_modules=[
        Extension(
            "repro.control._native",
            ["repro/control/_native.c"],
            depends=["repro/native_table.py", "setup.py"],  # rebuild when the table or flags change
            optional=True,
        ),
    ],
    cmdclass={"build_ext": StrictBuildExt},
)
