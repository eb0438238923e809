# Tune computed torque's kp and kv for the worst case of nominal and payload (docs/sweeps.md):
# `torque-control tune config/sweeps/tune_computed_torque.yaml --trials 20 --out tune`
# writes tune/tune_trials.csv, tune/best_gains.yaml (for `bringup --config` or the controller
# node's --params-file) and tune/tune_pareto.png. A few minutes on two cores.
arms: [iiwa]
laws: [computed_torque]
scenarios: [nominal, payload]
seeds: [0]
durations: [2.0]
torque_qp: [none]
tune:
  gains:
    computed_torque.kp: {low: 10.0, high: 20000.0, log: true}
    computed_torque.kv: {low: 1.0, high: 2000.0, log: true}
  metric: rms_error
  objective: worst
  seed: 0
