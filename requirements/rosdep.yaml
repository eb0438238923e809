# rosdep definitions for the Python packages that ros/rosdistro has no key for (neither a
# system package nor a *-pip key in rosdep/python.yaml). Register once, then rosdep resolves them:
#   echo "yaml file://$PWD/requirements/rosdep.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-torque-control.list && rosdep update
python3-osqp-pip:
  debian:
    pip:
      packages: [osqp]
  fedora:
    pip:
      packages: [osqp]
  osx:
    pip:
      packages: [osqp]
  ubuntu:
    pip:
      packages: [osqp]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-toppra-pip:
  debian:
    pip:
      packages: [toppra]
  fedora:
    pip:
      packages: [toppra]
  osx:
    pip:
      packages: [toppra]
  ubuntu:
    pip:
      packages: [toppra]
python3-threadpoolctl-pip:
  debian:
    pip:
      packages: [threadpoolctl]
  fedora:
    pip:
      packages: [threadpoolctl]
  osx:
    pip:
      packages: [threadpoolctl]
  ubuntu:
    pip:
      packages: [threadpoolctl]
python3-ray-pip:
  debian:
    pip:
      packages: [ray]
  fedora:
    pip:
      packages: [ray]
  osx:
    pip:
      packages: [ray]
  ubuntu:
    pip:
      packages: [ray]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  fedora:
    pip:
      packages: [optuna]
  osx:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]
