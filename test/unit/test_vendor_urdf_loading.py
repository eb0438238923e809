"""The plant loads what pinocchio loads (issue 21, items 1-2), as vendors ship URDFs: meshes
named by package:// URIs it cannot resolve (PyBullet refused the whole file: "Cannot load
URDF file"), links without <inertial> (PyBullet gave them 1 kg, pinocchio 0 kg: the truth and
the model differed by up to 5.9 N m, and nothing noticed), and PyBullet's C-level warnings
on stdout, inside `sim --json`."""

import json
import os
import subprocess
import xml.etree.ElementTree as ET

import pybullet as p
import pytest
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control_sim import pybullet_urdf
from torque_control_sim.generated_arms import Joint, arm_urdf
from torque_control_sim.plant import PyBulletPlant

from process_helpers import INSTALL_LIB

MESH = '<geometry><mesh filename="package://vendor_description/meshes/{}.stl"/></geometry>'


def vendor_like_urdf(tmp_path) -> str:
    """A generated 3-joint arm as a vendor ships it: every link's visual and collision a
    package:// mesh that is not on this machine, a massless link between two joints (no
    <inertial>), and a flange without <inertial> on a fixed joint."""
    xml = arm_urdf("vendor_like", [Joint("revolute", "z", 0.3, 2.0, -2.0, 2.0),
                                   Joint("revolute", "y", 0.3, 1.5, -2.0, 2.0),
                                   Joint("revolute", "y", 0.2, 1.0, -2.0, 2.0),
                                   Joint("revolute", "z", 0.1, 0.5, -2.0, 2.0)])
    root = ET.fromstring(xml)
    for link in root.iter("link"):
        name = link.get("name")
        for kind in ("visual", "collision"):
            link.append(ET.fromstring(f"<{kind}>{MESH.format(name)}</{kind}>"))
        if name == "link3":  # massless, between joint3 and joint4
            link.remove(link.find("inertial"))
    root.append(ET.fromstring('<link name="flange"><visual>' + MESH.format("flange")
                              + "</visual></link>"))
    root.append(ET.fromstring('<joint name="flange_joint" type="fixed"><parent link="link4"/>'
                              '<child link="flange"/><origin xyz="0 0 0.1"/></joint>'))
    path = tmp_path / "vendor_like.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return str(path)


def test_a_vendor_like_urdf_loads_and_the_plant_is_the_model(tmp_path):
    model = RobotModel.from_urdf(vendor_like_urdf(tmp_path))
    with PyBulletPlant(model) as plant:
        assert plant.check_agreement(states=20, seed=3) < 1e-12
        masses = {p.getJointInfo(plant.body, j, physicsClientId=plant.client)[12].decode():
                  p.getDynamicsInfo(plant.body, j, physicsClientId=plant.client)[0]
                  for j in range(p.getNumJoints(plant.body, physicsClientId=plant.client))}
        assert masses["link3"] == 0.0 and masses["flange"] == 0.0  # as pinocchio reads them
        assert masses["link2"] == 1.5
        assert plant.notes == []  # no GUI: no geometry loaded, nothing to say


def test_a_plant_that_differs_from_its_model_is_refused_naming_the_joint(tmp_path):
    model = RobotModel.from_urdf(vendor_like_urdf(tmp_path))
    with PyBulletPlant(model) as plant:
        plant.model = model.with_payload(0.5)  # the model 0.5 kg heavier than the plant
        with pytest.raises(TorqueControlError, match=r"disagree on .*vendor_like.urdf: inverse "
                                                     r"dynamics differs by .* N m at joint "):
            plant.check_agreement()


def test_meshes_are_looked_up_by_package_uri(tmp_path, monkeypatch):
    share = tmp_path / "prefix" / "share" / "vendor_description" / "meshes"
    share.mkdir(parents=True)
    (share / "a.stl").write_text("solid a\nendsolid a\n")
    ros_path = tmp_path / "src" / "other_description" / "meshes"
    ros_path.mkdir(parents=True)
    (ros_path / "b.stl").write_text("solid b\nendsolid b\n")
    given = tmp_path / "given" / "third_description"
    given.mkdir(parents=True)
    (given / "c.stl").write_text("solid c\nendsolid c\n")
    (tmp_path / "beside.stl").write_text("solid d\nendsolid d\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "prefix"))
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "src"))
    roots = pybullet_urdf.search_roots([str(tmp_path / "given")])
    here = str(tmp_path)
    found = {uri: pybullet_urdf.find_mesh(uri, here, roots) for uri in (
        "package://vendor_description/meshes/a.stl", "package://other_description/meshes/b.stl",
        "package://third_description/c.stl", "beside.stl", f"file://{tmp_path}/beside.stl",
        "package://vendor_description/meshes/missing.stl", "package://nowhere/x.stl")}
    assert found == {
        "package://vendor_description/meshes/a.stl": str(share / "a.stl"),
        "package://other_description/meshes/b.stl": str(ros_path / "b.stl"),
        "package://third_description/c.stl": str(given / "c.stl"),
        "beside.stl": str(tmp_path / "beside.stl"),
        f"file://{tmp_path}/beside.stl": str(tmp_path / "beside.stl"),
        "package://vendor_description/meshes/missing.stl": None,
        "package://nowhere/x.stl": None}


def test_with_a_gui_found_meshes_stay_and_missing_ones_go_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", "")
    monkeypatch.setenv("ROS_PACKAGE_PATH", "")
    meshes = tmp_path / "mine" / "vendor_description" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "link1.stl").write_text("solid l\nendsolid l\n")
    root = ET.parse(vendor_like_urdf(tmp_path)).getroot()
    notes = pybullet_urdf.prepare(root, str(tmp_path), gui=True,
                                  search_paths=[str(tmp_path / "mine")])
    kept = [m.get("filename") for m in root.iter("mesh")]
    assert kept == [str(meshes / "link1.stl")] * 2  # link1's visual and collision
    assert len(notes) == 1 and notes[0].startswith("9 mesh(es) not found") \
        and "package://vendor_description/meshes/base.stl" in notes[0]
    bare = ET.parse(vendor_like_urdf(tmp_path)).getroot()
    assert pybullet_urdf.prepare(bare, str(tmp_path), gui=False) == []
    assert not [e for kind in ("visual", "collision") for e in bare.iter(kind)]


def test_sim_json_output_parses_on_a_vendor_like_urdf(tmp_path):
    out = subprocess.run(
        [os.path.join(INSTALL_LIB, "torque-control"), "sim", "--controller", "computed_torque",
         "--robot", vendor_like_urdf(tmp_path), "--duration", "0.2", "--json"],
        capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)  # nothing of PyBullet's in it
    assert metrics["robot"].endswith("vendor_like.urdf")
    assert metrics["rms_error"] < 1e-3  # computed torque on its exact model


def test_adaptive_inverse_dynamics_refuses_a_massless_body_in_one_line(tmp_path):
    """(Before: "unexpected LinAlgError: Matrix is not positive definite".)"""
    out = subprocess.run(
        [os.path.join(INSTALL_LIB, "torque-control"), "sim", "--controller",
         "adaptive_inverse_dynamics", "--robot", vendor_like_urdf(tmp_path), "--duration", "0.1"],
        capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stdout == "", (out.stdout, out.stderr)
    assert out.stderr.strip().splitlines() == [
        "torque-control sim: error: adaptive_inverse_dynamics: the body moved by joint(s) "
        "joint3 is massless in the model (a link without <inertial>?); its estimate is kept "
        "physically consistent, which needs a mass > 0: give the link an <inertial> in the "
        "URDF, or use passivity_adaptive"]


XACRO = """<?xml version="1.0"?>
<robot name="two" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="link_mass" default="1.0"/>
  <xacro:macro name="arm_link" params="name">
    <link name="${name}"><inertial><origin xyz="0 0 0.15"/><mass value="$(arg link_mass)"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  </xacro:macro>
  <link name="base"/>
  <xacro:arm_link name="l1"/>
  <xacro:arm_link name="l2"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
    <origin xyz="0 0 0.3"/><limit lower="-2" upper="2" effort="100" velocity="2"/></joint>
</robot>
"""


def test_a_xacro_description_is_expanded_with_its_arguments(tmp_path):
    """Vendors ship .urdf.xacro (issue 21, item 7): expanded by the xacro package, its
    <xacro:arg> values given as --xacro-arg name:=value."""
    path = tmp_path / "two.urdf.xacro"
    path.write_text(XACRO)
    assert RobotModel.from_urdf(str(path)).parameters()[0::10].tolist() == [1.0, 1.0]
    heavy = RobotModel.from_urdf(str(path), xacro_args={"link_mass": "2.5"})
    assert heavy.parameters()[0::10].tolist() == [2.5, 2.5]
    sim = [os.path.join(INSTALL_LIB, "torque-control"), "sim", "--controller",
           "computed_torque", "--robot", str(path), "--duration", "0.2", "--json"]
    out = subprocess.run([*sim, "--xacro-arg", "link_mass:=2.5"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rms_error"] < 1e-3
    bad = subprocess.run([*sim, "--xacro-arg", "link_mass=2.5"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "expected NAME:=VALUE, got 'link_mass=2.5'" in bad.stderr
    path.write_text(XACRO.replace('<xacro:arg name="link_mass" default="1.0"/>', ""))
    with pytest.raises(TorqueControlError, match=r"cannot expand xacro .*two.urdf.xacro: "
                                                 r".*link_mass"):
        RobotModel.from_urdf(str(path))
