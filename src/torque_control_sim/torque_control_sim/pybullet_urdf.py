"""The URDF PyBullet loads for the plant: the model's, geometry left out (or, with a GUI,
meshes found or left out), massless links made explicit, C-level messages captured
(docs/math.md section 15)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ET

GEOMETRY = ("visual", "collision")


def search_roots(search_paths=()) -> list[tuple[str, bool]]:
    """Where `package://PKG/...` is looked for, in order: the given paths, the ament index
    (`AMENT_PREFIX_PATH`'s share/), `ROS_PACKAGE_PATH`."""
    roots = [(os.path.expanduser(d), True) for d in search_paths]
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        roots.append((os.path.join(prefix, "share"), True))
    for d in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        roots.append((d, True))
    return roots


def find_mesh(filename: str, urdf_dir: str, roots) -> str | None:
    """The readable file a URDF mesh `filename` names (`package://`, `file://`, relative to the
    URDF), or None."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = []
        for root, _ in roots:
            candidates.append(os.path.join(root, package, rest))
            if os.path.basename(os.path.normpath(root)) == package:
                candidates.append(os.path.join(root, rest))
        candidates += [os.path.join(urdf_dir, package, rest), os.path.join(urdf_dir, rest)]
    elif filename.startswith("file://"):
        candidates = [filename[len("file://"):]]
    else:
        candidates = [os.path.join(urdf_dir, filename)]
    return next((c for c in candidates if os.path.isfile(c) and os.access(c, os.R_OK)), None)


def prepare(root: ET.Element, urdf_dir: str, gui: bool, search_paths=()) -> list[str]:
    """Edit `root` (a parsed URDF) for PyBullet in place; returns the one-line notes."""
    for link in root.iter("link"):
        if link.find("inertial") is None:  # massless, as pinocchio reads it
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0",
                          izz="0")
    missing = []
    roots = search_roots(search_paths) if gui else []
    for link in root.iter("link"):
        for element in [e for kind in GEOMETRY for e in link.findall(kind)]:
            mesh = element.find("geometry/mesh")
            found = None
            if gui and mesh is not None:
                found = find_mesh(mesh.get("filename", ""), urdf_dir, roots)
                if found is None:
                    missing.append(mesh.get("filename", ""))
            if not gui or (mesh is not None and found is None):
                link.remove(element)
            elif found is not None:
                mesh.set("filename", found)
    if not missing:
        return []
    return [f"{len(missing)} mesh(es) not found, the arm is shown without them (the dynamics "
            f"need none; look-up: package:// under the mesh search paths, the ament index "
            f"and ROS_PACKAGE_PATH): {', '.join(sorted(set(missing))[:3])}"
            + (" ..." if len(set(missing)) > 3 else "")]


@contextlib.contextmanager
def captured_output(lines: list):
    """File descriptors 1 and 2 into a temporary file for the block; its non-empty lines are
    appended to `lines`."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield lines
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace")
            lines += [line.strip() for line in text.splitlines() if line.strip()]
