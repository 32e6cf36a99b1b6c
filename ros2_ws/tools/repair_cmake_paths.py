"""Repair the CMake config files that the ros-jazzy-* wheels install.

The wheels were built in a manylinux image, so their CMake files under ``<venv>/share`` still name
that image's Python include directory and numpy include directory. CMake then stops with
``Imported target "std_msgs::std_msgs__rosidl_generator_py" includes non-existent path``.
This replaces both with this interpreter's paths. Idempotent.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def repair(prefix: Path) -> int:
    """Rewrite the build machine's paths in every .cmake file under prefix/share; return count."""
    replacements = {
        BUILD_NUMPY_INCLUDE: numpy.get_include(),
        BUILD_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    return changed


if __name__ == "__main__":
    root = Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix)
    print(f"[voxpose] CMake path repair: {repair(root)} files updated under {root / 'share'}")
