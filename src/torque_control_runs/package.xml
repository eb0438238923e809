<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>torque_control_runs</name>
  <version>0.1.0</version>
  <description>ROS-free runs of torque_control: the MCAP recording format, its reader and writer, offline replay, reports, simulation recording, and the ROS-free commands (sim, scenarios, replay, report).</description>
  <maintainer email="dev@torque-control.invalid">torque_control developers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <exec_depend>torque_control</exec_depend>
  <exec_depend>torque_control_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ray-pip</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
