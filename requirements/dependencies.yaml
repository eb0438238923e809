# The one table between requirements/*.txt (PyPI names, what the venv installs) and the rosdep
# keys of the package.xml files (what `rosdep install --from-paths src` installs on a system
# ROS 2 Jazzy). test/unit/test_dependencies.py keeps the two in sync, both ways.
# Where a key comes from: rosdistro = ros/rosdistro rosdep/base.yaml or rosdep/python.yaml,
# jazzy = a released ROS 2 Jazzy package (jazzy/distribution.yaml), local = requirements/rosdep.yaml.

# PyPI requirement of base.txt / test.txt -> rosdep key (null: declared by no package, why given)
requirements:
  colcon-common-extensions: null      # the workspace's build tool, not a package's dependency
  setuptools: python3-setuptools      # rosdistro; buildtool of every ament_python package
  pin: pinocchio                      # jazzy: ros-jazzy-pinocchio 4.1.0, with the Python bindings
  numpy: python3-numpy                # rosdistro (system package)
  scipy: python3-scipy                # rosdistro (system package)
  osqp: python3-osqp-pip              # local: rosdistro has no osqp key
  toppra: python3-toppra-pip          # local: rosdistro has no toppra key (time scaling)
  threadpoolctl: python3-threadpoolctl-pip  # local: one BLAS thread in identification
  pybullet: python3-pybullet-pip      # rosdistro (pip key)
  mcap: python3-mcap-pip              # local: rosdistro has no key for the mcap reader/writer
  mcap-ros2-support: mcap-ros2-support  # rosdistro (pip key, spelled without python3-)
  rosbags: python3-rosbags-pip        # rosdistro (pip key); the recorder tests' second reader
  matplotlib: python3-matplotlib      # rosdistro (system package)
  pyyaml: python3-yaml                # rosdistro (system package)
  xacro: xacro                        # jazzy: ros-jazzy-xacro; vendors' .urdf.xacro descriptions
  pytest: python3-pytest              # rosdistro (system package)
  hypothesis: python3-hypothesis      # rosdistro (system package)
  ruff: null                          # the linter `make test` runs before pytest; no package imports it
  pytest-xdist: null                  # `make test-fast` on both cores; no package's tests need it
  execnet: null                       # pytest-xdist's own dependency (pinned with it)
  example-robot-data: example-robot-data  # jazzy: ros-jazzy-example-robot-data; vendors' arm URDFs
  jrl-cmakemodules: null              # example-robot-data's build dependency (pinned with it)
  ray: python3-ray-pip                # local: rosdistro has no ray key (sweeps, tune, replay of many)
  optuna: python3-optuna-pip          # local: rosdistro has no optuna key (tune's TPE searcher)
  pandas: python3-pandas              # rosdistro (system package); sweep --parquet
  pyarrow: null                       # pandas' Parquet engine, imported by pandas only (ray[tune] brings it too)

# PyPI wheels of ros.txt -> the ROS packages they provide (a system ROS has them as packages)
ros_wheels:
  ros-jazzy-rclpy: [rclpy, rcl_interfaces, builtin_interfaces, rosgraph_msgs, lifecycle_msgs]
  ros-jazzy-common-interfaces: [std_msgs, sensor_msgs, trajectory_msgs, diagnostic_msgs]
  ros-jazzy-rmw-fastrtps-cpp: []      # the middleware; a system ROS brings its default RMW
  ros-jazzy-ament-package: []         # colcon's ament_python build, no package names it

# ROS packages declared that no PyPI wheel provides: only a system ROS has them
system_ros_only:
  tf2_msgs: the /tf messages (published live where installed)
  ament_index_python: bringup and the bench find the installed nodes
  launch: sim.launch.py
  launch_ros: sim.launch.py
  ros2launch: ros2 launch torque_control_ros sim.launch.py
  ros2lifecycle: ros2 lifecycle get/set /controller (README)

# top-level Python module -> rosdep key: what an `import` in a package needs declared
imports:
  numpy: python3-numpy
  scipy: python3-scipy
  pinocchio: pinocchio
  osqp: python3-osqp-pip
  toppra: python3-toppra-pip
  threadpoolctl: python3-threadpoolctl-pip
  pybullet: python3-pybullet-pip
  pybullet_data: python3-pybullet-pip
  mcap: python3-mcap-pip
  mcap_ros2: mcap-ros2-support
  matplotlib: python3-matplotlib
  yaml: python3-yaml
  xacro: xacro
  ray: python3-ray-pip
  optuna: python3-optuna-pip
  pandas: python3-pandas
  setuptools: python3-setuptools
  rclpy: rclpy
  rcl_interfaces: rcl_interfaces
  builtin_interfaces: builtin_interfaces
  std_msgs: std_msgs
  sensor_msgs: sensor_msgs
  trajectory_msgs: trajectory_msgs
  diagnostic_msgs: diagnostic_msgs
  rosgraph_msgs: rosgraph_msgs
  lifecycle_msgs: lifecycle_msgs
  tf2_msgs: tf2_msgs
  ament_index_python: ament_index_python
  launch: launch
  launch_ros: launch_ros
