"""Every package.xml says exactly what its package imports, and the packages depend the way the
data flows (ARCHITECTURE.md): the stages on voxpose_common and voxpose_msgs only, the studio on
voxpose_common only, the product (voxpose_tools, voxpose_eval) never on the benchmarks
(voxpose_bench), nothing below on what is above it.

Imports are read from the sources with `ast` (top-level and inside functions alike), so an
import hidden in a function to dodge a cycle counts.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from xml.etree import ElementTree

import pytest

from graph_helpers import ROOT

SRC = ROOT / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())

# third-party module -> its rosdep key (what a package.xml names)
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "cv2": "python3-opencv",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "zstandard": "python3-zstandard",
    "PIL": "python3-pil",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    "rclpy": "rclpy",
    "ament_index_python": "ament_index_python",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "builtin_interfaces": "builtin_interfaces",
    "std_msgs": "std_msgs",
    "geometry_msgs": "geometry_msgs",
    "sensor_msgs": "sensor_msgs",
    "visualization_msgs": "visualization_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "tf2_msgs": "tf2_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "std_srvs": "std_srvs",
    "rcl_interfaces": "rcl_interfaces",
}
# modules with no rosdep key: pinned in ros2_ws/requirements-base.txt instead
PIP_ONLY = {"rosbags": "rosbags", "mcap": "mcap", "mcap_ros2": "mcap-ros2-support", "ai_edge_litert": "ai-edge-litert"}
# run-time dependencies that are not imports, and why
NOT_IMPORTED = {
    "voxpose_common": {"voxpose_msgs": "bag_io reads its .msg files (ament index)"},
    "voxpose_tools": {"voxpose_segmentation": "the supervisor and the launch file run segmentation_node",
                      "voxpose_tracker": "the supervisor and the launch file run tracker_node"},
}
# which voxpose packages each may depend on at run time (the data flow; ARCHITECTURE.md)
ALLOWED = {
    "voxpose_msgs": set(),
    "voxpose_common": {"voxpose_msgs"},
    "voxpose_capture": {"voxpose_common"},
    "voxpose_segmentation": {"voxpose_common", "voxpose_msgs"},
    "voxpose_carving": {"voxpose_common", "voxpose_msgs"},
    "voxpose_tracker": {"voxpose_common", "voxpose_msgs"},
    "voxpose_sim": {"voxpose_common"},
    "voxpose_eval": {"voxpose_common", "voxpose_msgs", "voxpose_sim"},
    "voxpose_tools": {"voxpose_common", "voxpose_msgs", "voxpose_capture", "voxpose_segmentation",
                      "voxpose_carving", "voxpose_tracker", "voxpose_sim", "voxpose_eval"},
    # the benchmarks: above everything, the product's tools included; nothing depends on them
    "voxpose_bench": {"voxpose_common", "voxpose_msgs", "voxpose_sim", "voxpose_segmentation", "voxpose_carving",
                      "voxpose_tracker", "voxpose_capture", "voxpose_eval", "voxpose_tools"},
}


def imported_modules(files: list[Path]) -> set[str]:
    """Top-level names of every absolute import in the files."""
    out: set[str] = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                out.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out


def keys_of(modules: set[str], own: str) -> set[str]:
    """The rosdep keys (voxpose packages by name) that the modules need; stdlib left out."""
    keys = set()
    for m in modules - set(sys.stdlib_module_names) - {own, "__future__"}:
        if m.startswith("voxpose_"):
            keys.add(m)
        elif m in ROSDEP_KEYS:
            keys.add(ROSDEP_KEYS[m])
        elif m not in PIP_ONLY:
            raise AssertionError(f"{own}: imports {m}: add its rosdep key to ROSDEP_KEYS (or PIP_ONLY)")
    return keys


def declared(pkg: str) -> tuple[set[str], set[str]]:
    """(run-time, test) dependencies of a package.xml."""
    root = ElementTree.parse(SRC / pkg / "package.xml").getroot()
    run = {e.text.strip() for tag in ("depend", "exec_depend") for e in root.iter(tag)}
    test = {e.text.strip() for e in root.iter("test_depend")}
    return run, test


def sources(pkg: str) -> tuple[list[Path], list[Path]]:
    """(the package's own modules and launch files, its unit tests)."""
    base = SRC / pkg
    own = sorted((base / pkg).rglob("*.py")) + sorted((base / "launch").glob("*.py"))
    return own, sorted((base / "test").rglob("*.py"))


PYTHON_PACKAGES = [p for p in PACKAGES if (SRC / p / p).is_dir()]


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_package_xml_says_exactly_what_the_package_imports(pkg: str) -> None:
    own, tests = sources(pkg)
    run_needed = keys_of(imported_modules(own), pkg) | set(NOT_IMPORTED.get(pkg, {}))
    run_declared, test_declared = declared(pkg)
    assert run_needed - run_declared == set(), f"{pkg}/package.xml lacks exec_depend on these"
    assert run_declared - run_needed == set(), f"{pkg}/package.xml declares these, its modules import none"
    test_needed = keys_of(imported_modules(tests), pkg) - run_declared
    assert test_needed - test_declared == set(), f"{pkg}/package.xml lacks test_depend on these"
    assert test_declared - test_needed - {"python3-pytest"} == set(), f"{pkg}: test_depend its tests do not use"


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_packages_depend_the_way_the_data_flows(pkg: str) -> None:
    run_declared, _ = declared(pkg)
    voxpose = {d for d in run_declared if d.startswith("voxpose_")}
    assert voxpose <= ALLOWED[pkg], f"{pkg} depends on {sorted(voxpose - ALLOWED[pkg])} against the data flow"


def test_the_allowed_graph_has_no_cycle() -> None:
    """Checked on the declared dependencies, so that the order above is a real layering."""
    graph = {p: {d for d in declared(p)[0] if d.startswith("voxpose_")} for p in PYTHON_PACKAGES}
    done: set[str] = set()

    def visit(p: str, path: tuple[str, ...]) -> None:
        assert p not in path, f"dependency cycle: {' -> '.join(path + (p,))}"
        if p in done:
            return
        for d in graph.get(p, ()):
            visit(d, path + (p,))
        done.add(p)

    for p in graph:
        visit(p, ())


def public_names(pkg: str) -> list[str] | None:
    """The package's `__all__`, or None."""
    for node in ast.parse((SRC / pkg / pkg / "__init__.py").read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            return list(ast.literal_eval(node.value))
    return None


def public_modules(pkg: str) -> list[str] | None:
    """The package's `__all__` when it names modules (the modules other packages and tests may
    use), else None: a package whose `__all__` names functions and classes."""
    names = public_names(pkg)
    if names is None or not all((SRC / pkg / pkg / f"{m}.py").is_file() for m in names):
        return None
    return names


def used_modules(files: list[Path], pkg: str) -> set[str]:
    """The modules of `pkg` that the files import (`from pkg.m import x`, `import pkg.m`, `from pkg
    import m`) or name whole in a string (`python -m pkg.m`)."""
    out: set[str] = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == pkg:
                names = [f"{pkg}.{a.name}" for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                names = [node.value] if re.fullmatch(rf"{pkg}\.\w+", node.value) else []
            out.update(n.split(".")[1] for n in names if n.startswith(pkg + "."))
    return out


PUBLIC_API = [p for p in PYTHON_PACKAGES if public_modules(p) is not None]
NAMED_API = [p for p in PYTHON_PACKAGES if public_names(p) is not None and public_modules(p) is None]


def test_the_product_and_the_benchmarks_name_their_public_api() -> None:
    assert {"voxpose_eval", "voxpose_bench", "voxpose_tools"} <= set(PUBLIC_API)


@pytest.mark.parametrize("pkg", PUBLIC_API)
def test_all_names_what_other_packages_and_tests_use(pkg: str) -> None:
    """`__all__` names exactly the package's modules that other packages, the tests (its own and
    those in test/) and the `voxpose` wrapper use: no more, no less."""
    public = public_modules(pkg) or []
    assert all((SRC / pkg / pkg / f"{m}.py").is_file() for m in public), f"{pkg}.__all__ names no such module"
    users = [f for f in SRC.rglob("*.py") if f.relative_to(SRC).parts[0] != pkg]
    users += sorted((SRC / pkg / "test").rglob("*.py")) + sorted((ROOT / "test").glob("*.py"))
    used = used_modules(users, pkg) | set(re.findall(rf"python -m {pkg}\.(\w+)", (ROOT / "ros2_ws" / "voxpose").read_text()))
    assert used - set(public) == set(), f"used from outside {pkg} but not in its __all__"
    assert set(public) - used == set(), f"in {pkg}.__all__ but used by no other package, test or the wrapper"


@pytest.mark.parametrize("pkg", NAMED_API)
def test_a_named_api_is_what_other_packages_import(pkg: str) -> None:
    """A package whose `__all__` names functions and classes defines them all (in its
    `__init__.py`), and the other packages' modules (not the tests) import from it those names only,
    or its node executable."""
    tree = ast.parse((SRC / pkg / pkg / "__init__.py").read_text())
    defined = {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    public = set(public_names(pkg) or [])
    assert public <= defined, f"{pkg}.__all__ names what its __init__ does not define: {sorted(public - defined)}"
    bad = []
    for f in SRC.rglob("*.py"):
        parts = f.relative_to(SRC).parts
        if parts[0] == pkg or "test" in parts:
            continue
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == pkg:
                bad += [f"{f.relative_to(ROOT)}: {a.name}" for a in node.names if a.name not in public]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith(pkg + "."):
                bad.append(f"{f.relative_to(ROOT)}: {node.module}")
    assert not bad, f"imports past {pkg}'s API:\n" + "\n".join(bad)


def test_pip_only_modules_are_pinned() -> None:
    pins = (ROOT / "ros2_ws" / "requirements-base.txt").read_text()
    for dist in PIP_ONLY.values():
        assert re.search(rf"^{dist}==\S+", pins, re.M), f"{dist} is not pinned in requirements-base.txt"


def test_the_scan_sees_imports_inside_functions(tmp_path: Path) -> None:
    """The checker itself: an import inside a function is found, a relative one and stdlib are not keys."""
    f = tmp_path / "m.py"
    f.write_text("import os\nfrom . import x\n\ndef g():\n    from voxpose_sim.studio import render\n"
                 "    import numpy as np\n")
    assert imported_modules([f]) == {"os", "voxpose_sim", "numpy"}
    assert keys_of(imported_modules([f]), "voxpose_tracker") == {"voxpose_sim", "python3-numpy"}
    with pytest.raises(AssertionError, match="torch"):
        keys_of({"torch"}, "voxpose_tracker")


def test_the_api_scan_sees_every_way_of_using_a_module(tmp_path: Path) -> None:
    """The checker itself: each form of use names the module; other packages' and prose are not it."""
    f = tmp_path / "m.py"
    f.write_text("import voxpose_x.a\nfrom voxpose_x import b\nfrom voxpose_x.c import f\nimport voxpose_xy.g\n\n"
                 "def g():\n    from voxpose_x.d.inner import h\n    return ['-m', 'voxpose_x.e', 'see voxpose_x.z']\n")
    assert used_modules([f], "voxpose_x") == {"a", "b", "c", "d", "e"}
