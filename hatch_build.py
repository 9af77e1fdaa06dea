"""Build hook: compile the env's step kernel (``cable_comanip_env/task/_step_kernel.c``).

Hatchling runs it for wheels and editable installs (``[tool.hatch.build.targets.wheel.hooks.custom]``
in pyproject.toml). The kernel is an optional speed-up: where no C compiler or Python headers are
found, the hook says so and the package installs without it (the env then runs its Python path,
which gives the same numbers). An editable install puts the compiled module next to its source;
re-run ``pip install -e .`` after editing the C file.

setuptools does the compiling (its ``build_ext`` knows every platform's compiler and flags), NumPy
gives its C headers; both are build requirements only.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from typing import Any, Dict

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

KERNEL = "cable_comanip_env.task._step_kernel"
SOURCE = os.path.join("cable_comanip_env", "task", "_step_kernel.c")


class StepKernelBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: Dict[str, Any]) -> None:
        self._build_dir = None
        if self.target_name != "wheel":
            return
        build_dir = self._build_dir = tempfile.mkdtemp(prefix="cable-comanip-kernel-")  # removed in finalize
        try:
            built = self._compile(build_dir)
        except Exception as error:  # no compiler, no headers: install the Python path only
            self.app.display_warning(f"cable_comanip_env: the step kernel was not compiled ({error}); "
                                     "the env runs its Python path (same results, slower)")
            return
        name = os.path.basename(built)
        if version == "editable":  # imported from the source tree
            shutil.copyfile(built, os.path.join(self.root, "cable_comanip_env", "task", name))
        else:
            build_data["force_include"][built] = f"cable_comanip_env/task/{name}"
        build_data["pure_python"] = False
        build_data["infer_tag"] = True

    def finalize(self, version: str, build_data: Dict[str, Any], artifact_path: str) -> None:
        if self._build_dir is not None:
            shutil.rmtree(self._build_dir, ignore_errors=True)

    def _compile(self, build_dir: str) -> str:
        import numpy
        from setuptools import Distribution, Extension
        from setuptools.command.build_ext import build_ext

        # No fused multiply-add: the kernel must round every product and sum as Python does.
        flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
        extension = Extension(KERNEL, sources=[os.path.join(self.root, SOURCE)], include_dirs=[numpy.get_include()],
                              extra_compile_args=flags)
        command = build_ext(Distribution({"name": "cable-comanip-env", "ext_modules": [extension]}))
        command.build_lib = os.path.join(build_dir, "lib")
        command.build_temp = os.path.join(build_dir, "temp")
        command.ensure_finalized()
        command.run()
        return command.get_ext_fullpath(KERNEL)
