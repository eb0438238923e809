# The simulated run: KUKA iiwa carrying an unknown 3 kg payload, tracking the standard
# sinusoid with the Slotine-Li adaptive law, plant and controller in lockstep at 1 kHz.
# A standard ROS 2 params file (node_name: ros__parameters), read by
# `torque-control bringup --config config/sim.yaml` and `ros2 launch torque_control_ros
# sim.launch.py` (installed as share/torque_control_ros/config/sim.yaml), or by one node:
# `controller --ros-args --params-file config/sim.yaml`.
# Gains are per law, `<law>.<gain>`, a scalar or one value per joint; unset = the law's
# defaults. Every parameter's range and meaning is in its descriptor
# (`ros2 param describe /controller <name>`).
plant:
  ros__parameters:
    robot: iiwa
    scenario: payload             # the truth: nominal, payload, inertia_error, friction, ...
    dt: 0.001                     # [s]
    mode: lockstep                # or realtime (paced by the wall clock)
    command_topic: /controller/commands
    command_timeout: 0.05         # [s] wall, then the hold (gravity + stiff PD, nominal model)
    command_max_age: 0.005        # [s] sim: realtime applies no answer to an older state
    stale_command: wait           # realtime: sim time waits for a late answer (or: hold)
    hold_stiffness: 25000.0       # [1/s^2] tau = g(q) + M(q) (kp (q_h - q) - kd v)
    hold_damping: 320.0           # [1/s] kd
trajectory:
  ros__parameters:
    robot: iiwa
    motion: sinusoid              # the standard sinusoid: every joint about its range centre
    duration: 10.0                # [s]
    sample_dt: 0.01               # [s] between trajectory points (quintic in between)
controller:
  ros__parameters:
    robot: iiwa
    # What the controller is told about the truth (its default gains are designed from it):
    # a payload of up to 3 kg, 5 cm beyond the flange.
    uncertainty.payload_mass: [0.0, 3.0]      # [kg]
    uncertainty.payload_com: [0.0, 0.0, 0.05]  # [m] in the last joint's frame
    controller_type: passivity_adaptive
    torque_qp.enabled: false
    torque_qp.weighting: mass_inverse
    torque_qp.solver: dual
    state_timeout: 0.25           # [s] wall
    blend_time: 0.05              # [s]
recorder:
  ros__parameters:
    compression: zstd
