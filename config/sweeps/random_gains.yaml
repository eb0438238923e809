# Random gains on two arms, with and without the torque QP (docs/sweeps.md): 2 arms x 2
# scenarios x 2 QP settings x 6 gain draws = 48 runs of 1 s.
# `torque-control sweep config/sweeps/random_gains.yaml --out sweeps --parquet`
arms: [iiwa, panda]
laws: [computed_torque]
scenarios: [nominal, saturation]
seeds: [0]
durations: [1.0]
torque_qp: [none, default]
gains:
  sampling: random
  count: 6
  seed: 0
  values:
    computed_torque.kp: {low: 50.0, high: 5000.0, log: true}
    computed_torque.kv: [20.0, 40.0, 80.0]
