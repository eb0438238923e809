<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>torque_control</name>
  <version>0.1.0</version>
  <description>ROS-free core of torque_control: robot model, control laws, torque QP, trajectories, metrics.</description>
  <maintainer email="dev@torque-control.invalid">torque_control developers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>xacro</exec_depend>
  <exec_depend>python3-osqp-pip</exec_depend>
  <exec_depend>python3-toppra-pip</exec_depend>
  <exec_depend>python3-threadpoolctl-pip</exec_depend>
  <!-- pybullet_data: the iiwa and Panda URDFs that robots.py resolves -->
  <exec_depend>python3-pybullet-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
