# A first sweep (docs/sweeps.md): computed torque over a 2 x 2 gain grid, and passivity-based
# adaptive with its designed gains, on two scenarios and two seeds: 20 runs of 2 s,
# about half a minute on two cores. `torque-control sweep config/sweeps/quick.yaml` writes
# ./sweep.csv (or --out DIR); running it again skips the runs already there.
arms: [iiwa]
laws: [computed_torque, passivity_adaptive]
scenarios: [nominal, payload]
seeds: [0, 1]
durations: [2.0]
torque_qp: [none]
gains:
  sampling: grid
  values:
    computed_torque.kp: [100.0, 400.0]
    computed_torque.kv: [20.0, 40.0]
