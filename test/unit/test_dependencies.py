"""package.xml and requirements/*.txt declare the same dependencies, through the one table
requirements/dependencies.yaml: every requirement maps to a rosdep key some package.xml
declares, every declared key maps back, and every import of a package is declared by it."""

from __future__ import annotations

import ast
import os
import re
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SRC = os.path.join(ROOT, "src")
REQ = os.path.join(ROOT, "requirements")
DEPEND_TAGS = ("depend", "exec_depend", "build_depend", "buildtool_depend", "test_depend")


def table() -> dict:
    with open(os.path.join(REQ, "dependencies.yaml"), encoding="utf-8") as f:
        return yaml.safe_load(f)


def requirement_names(filename: str) -> list[str]:
    names = []
    with open(os.path.join(REQ, filename), encoding="utf-8") as f:
        for line in f:
            line = line.split("#")[0].strip()
            if line:
                names.append(re.split(r"[<>=!~\[; ]", line)[0].lower())
    return names


def packages() -> dict[str, dict[str, set[str]]]:
    """{package name: {tag: keys}} of every package.xml under src/."""
    out = {}
    for entry in sorted(os.listdir(SRC)):
        path = os.path.join(SRC, entry, "package.xml")
        if os.path.isfile(path):
            root = ET.parse(path).getroot()
            out[root.findtext("name")] = {
                tag: {e.text.strip() for e in root.findall(tag)} for tag in DEPEND_TAGS}
    return out


def declared(pkg: dict[str, set[str]], *tags: str) -> set[str]:
    return set().union(*(pkg[t] for t in (tags or DEPEND_TAGS)))


def imported_modules(package_dir: str) -> set[str]:
    """Top-level modules imported (absolute imports) by the package's Python files."""
    found = set()
    for base, _dirs, files in os.walk(package_dir):
        for name in files:
            if name.endswith(".py"):
                with open(os.path.join(base, name), encoding="utf-8") as f:
                    tree = ast.parse(f.read())
                for node in ast.walk(tree):
                    if isinstance(node, ast.Import):
                        found.update(a.name.split(".")[0] for a in node.names)
                    elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                        found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("filename", ["base.txt", "test.txt"])
def test_every_requirement_is_a_declared_dependency(filename):
    mapping = table()["requirements"]
    everything = set().union(*(declared(p) for p in packages().values()))
    for name in requirement_names(filename):
        assert name in mapping, f"{filename}: {name} has no row in requirements/dependencies.yaml"
        key = mapping[name]
        assert key is None or key in everything, (
            f"{filename}: {name} -> {key}: no package.xml declares it")


def test_every_ros_wheel_is_in_the_table():
    wheels = table()["ros_wheels"]
    for name in requirement_names("ros.txt"):
        assert name in wheels, f"ros.txt: {name} has no row in requirements/dependencies.yaml"


def test_every_declared_key_maps_back_to_a_requirement_or_ros():
    t, pkgs = table(), packages()
    required = set(requirement_names("base.txt")) | set(requirement_names("test.txt"))
    from_pip = {key: name for name, key in t["requirements"].items() if key}
    from_wheels = {k for keys in t["ros_wheels"].values() for k in keys}
    for pkg_name, pkg in pkgs.items():
        for key in declared(pkg):
            if key in pkgs or key in from_wheels or key in t["system_ros_only"]:
                continue
            assert key in from_pip, f"{pkg_name}: {key} is in no row of the table"
            assert from_pip[key] in required, (
                f"{pkg_name}: {key} -> {from_pip[key]} is in no requirements file")


def test_every_import_of_a_package_is_declared_by_it():
    t, pkgs = table(), packages()
    for pkg_name, pkg in pkgs.items():
        runtime = declared(pkg, "depend", "exec_depend", "buildtool_depend")
        for module in sorted(imported_modules(os.path.join(SRC, pkg_name))):
            if module in sys.stdlib_module_names or module in pkgs or module == "__future__":
                continue
            assert module in t["imports"], f"{pkg_name} imports {module}: no row in the table"
            assert t["imports"][module] in runtime, (
                f"{pkg_name} imports {module}: package.xml lacks {t['imports'][module]}")


def test_local_rosdep_keys_install_the_required_pip_package():
    """Keys of requirements/rosdep.yaml (those rosdistro lacks) install what the table says."""
    with open(os.path.join(REQ, "rosdep.yaml"), encoding="utf-8") as f:
        local = yaml.safe_load(f)
    mapping = table()["requirements"]
    for key, platforms in local.items():
        names = [n for n, k in mapping.items() if k == key]
        assert names, f"requirements/rosdep.yaml: {key} maps to no requirement"
        for platform in ("ubuntu", "debian"):
            assert platforms[platform]["pip"]["packages"] == names, (key, platform)
