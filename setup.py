"""Build hook: ship the firmware sources and the notebooks inside the wheel.

``pyproject.toml`` holds the metadata; this file only extends ``build_py`` so that the
wheel carries ``firmware/`` (without its ``build/`` outputs) as ``fuzzytrack/_firmware``
and ``notebooks/`` as ``fuzzytrack/_notebooks``: ``fuzzytrack firmware build``,
``virtual-robot`` and ``notebooks`` then work from an installed copy
(:func:`fuzzytrack.pic.toolchain.firmware_dir`, :func:`fuzzytrack.cli.notebooks.default_notebook_dir`).
``MANIFEST.in`` puts the same folders in the sdist, so a wheel built from it has them too.
An editable install reads them from the checkout instead.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

#: Checkout folder -> its place inside the installed packages.
SHIPPED = {"firmware": "fuzzytrack/_firmware", "notebooks": "fuzzytrack/_notebooks"}
_IGNORE = shutil.ignore_patterns("build", "__pycache__", "*.o", ".ipynb_checkpoints")


class BuildPyWithSources(build_py):
    """``build_py`` that also copies :data:`SHIPPED` into the build tree."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        root = Path(__file__).resolve().parent
        for src, dest in SHIPPED.items():
            if (root / src).is_dir():
                shutil.copytree(root / src, Path(self.build_lib) / dest, ignore=_IGNORE, dirs_exist_ok=True)


setup(cmdclass={"build_py": BuildPyWithSources})
