"""The optional C part: the control step (repro/control/_native.c). Everything else is in pyproject.toml.

`optional=True`: without a C compiler the install still succeeds and runs use the Python references
(`repro bench` and the run summaries say which control step ran)."""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

# No fused multiply-add and no fast-math: the C step must round exactly as the Python reference.
STRICT_FP = {"msvc": ["/O2", "/fp:precise"], "unix": ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c11"]}


class StrictBuildExt(build_ext):
    def build_extensions(self) -> None:
        args = STRICT_FP.get(self.compiler.compiler_type, STRICT_FP["unix"])
        for ext in self.extensions:
            ext.extra_compile_args = args
        super().build_extensions()


setup(
    ext_modules=[
        Extension("repro.control._native", ["repro/control/_native.c"], optional=True),
    ],
    cmdclass={"build_ext": StrictBuildExt},
)
