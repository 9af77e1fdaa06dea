"""Build hook: compile the package's C extension, the quadrotor's inner loop
(``cable_comanip_env/sim/robots/_lee_loop.c``).

Hatchling runs it for wheels and editable installs (``[tool.hatch.build.targets.wheel.hooks.custom]``
in pyproject.toml). They are an optional speed-up: where no C compiler or Python headers are
found, the hook says so and the package installs without them (the env then runs its Python
paths, which give the same numbers). An editable install puts the compiled modules next to their
sources; re-run ``pip install -e .`` after editing a C file.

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

#: The C extensions: module name -> source (each the compiled twin of Python code that stays the specification).
EXTENSIONS = {
    "cable_comanip_env.sim.robots._lee_loop": os.path.join("cable_comanip_env", "sim", "robots", "_lee_loop.c"),
}


class StepKernelBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: Dict[str, Any]) -> None:
        self._build_dir = None
        if self.target_name != "wheel":
            return
        build_dir = self._build_dir = tempfile.mkdtemp(prefix="cable-comanip-kernel-")  # removed in finalize
        try:
            built = self._compile(build_dir)
        except Exception as error:  # no compiler, no headers: install the Python paths only
            self.app.display_warning(f"cable_comanip_env: the C extensions were not compiled ({error}); "
                                     "the env runs its Python paths (same results, slower)")
            return
        for module, path in built.items():
            target = module.replace(".", "/").rsplit("/", 1)[0] + "/" + os.path.basename(path)
            if version == "editable":  # imported from the source tree
                shutil.copyfile(path, os.path.join(self.root, *target.split("/")))
            else:
                build_data["force_include"][path] = target
        build_data["pure_python"] = False
        build_data["infer_tag"] = True

    def finalize(self, version: str, build_data: Dict[str, Any], artifact_path: str) -> None:
        if self._build_dir is not None:
            shutil.rmtree(self._build_dir, ignore_errors=True)

    def _compile(self, build_dir: str) -> Dict[str, str]:
        """Compile every extension; their built files by module name."""
        import numpy
        from setuptools import Distribution, Extension
        from setuptools.command.build_ext import build_ext

        # No fused multiply-add: the C code must round every product and sum as Python does.
        flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
        extensions = [Extension(module, sources=[os.path.join(self.root, source)], include_dirs=[numpy.get_include()],
                                extra_compile_args=flags) for module, source in EXTENSIONS.items()]
        command = build_ext(Distribution({"name": "cable-comanip-env", "ext_modules": extensions}))
        command.build_lib = os.path.join(build_dir, "lib")
        command.build_temp = os.path.join(build_dir, "temp")
        command.ensure_finalized()
        command.run()
        return {module: command.get_ext_fullpath(module) for module in EXTENSIONS}
