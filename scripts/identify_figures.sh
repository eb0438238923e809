#!/usr/bin/env bash
# The identification loop measured with the simulator's truth known (issue 23, item 4;
# docs/identify.md): a 30 s excitation recorded on `payload` and on `friction`, identified,
# held out against a second excitation (another seed). Output in reports/identify/.
# Usage: scripts/identify_figures.sh [ROBOT] (default iiwa); ~4 min on the iiwa.
# NOISE="Q_STD V_STD" records with that measurement noise (reports/identify/ROBOT-noise).
set -eo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh >/dev/null
robot="${1:-iiwa}"
out="reports/identify/$robot${NOISE:+-noise}"
noise=()
if [ -n "${NOISE:-}" ]; then read -r -a noise <<< "--measurement-noise $NOISE"; fi
mkdir -p "$out"
torque-control excitation --robot "$robot" --duration 30 --period 10 --seed 0 --out "$out/excitation.yaml"
torque-control excitation --robot "$robot" --duration 30 --period 10 --seed 1 --out "$out/holdout.yaml"
for scenario in payload friction payload+friction; do
  for motion in excitation holdout; do
    torque-control sim --robot "$robot" --controller passivity --scenario "$scenario" \
      --excitation "$out/$motion.yaml" --duration 30 --record "$out/$scenario-$motion.mcap" \
      "${noise[@]}" > /dev/null
  done
done
torque-control identify "$out/payload-excitation.mcap" --holdout "$out/payload-holdout.mcap" \
  --identify payload,friction --out "$out/payload.yaml" | tee "$out/payload.txt"
torque-control identify "$out/friction-excitation.mcap" --holdout "$out/friction-holdout.mcap" \
  --identify friction --out "$out/friction.yaml" | tee "$out/friction.txt"
torque-control identify "$out/payload+friction-excitation.mcap" \
  --holdout "$out/payload+friction-holdout.mcap" --identify payload,friction \
  --out "$out/both.yaml" | tee "$out/both.txt"
python - "$robot" "$out" <<'PY'
import sys
import numpy as np
import yaml
from torque_control import bounds
from torque_control.model import RobotModel
from torque_control_sim import scenarios

robot, out = sys.argv[1:]
model = RobotModel.from_urdf(robot)
m_ref = bounds.reference_inertia(model)
truth_b = scenarios.FRICTION_VISCOUS_RATE * m_ref
truth_fc = scenarios.FRICTION_COULOMB_ACCELERATION * m_ref
pay = yaml.safe_load(open(f"{out}/payload.yaml"))["torque_control_identified"]["ros__parameters"]
fr = yaml.safe_load(open(f"{out}/friction.yaml"))["torque_control_identified"]["ros__parameters"]
mass = scenarios.payload_mass(model)
com = np.array(scenarios.PAYLOAD_COM)
rows = [("payload mass error", f"{abs(pay['payload']['mass'] / mass - 1) * 100:.3g} %", "2 %"),
        ("payload com error", f"{np.linalg.norm(np.array(pay['payload']['com']) - com) * 1e3:.3g} mm",
         "5 mm"),
        ("viscous b, worst joint", f"{np.max(np.abs(np.array(fr['friction']['viscous']) / truth_b - 1)) * 100:.3g} %", "5 %"),
        ("Coulomb f_c, worst joint", f"{np.max(np.abs(np.array(fr['friction']['coulomb']) / truth_fc - 1)) * 100:.3g} %", "5 %")]
for name, doc in (("payload", pay), ("friction", fr)):
    rms = doc["torque_rms"]
    ratio = np.linalg.norm(rms["holdout_identified"]) / np.linalg.norm(rms["holdout_nominal"])
    rows.append((f"held-out torque RMS / nominal ({name})", f"{ratio * 100:.3g} %", "10 %"))
# the gain: computed torque on `payload` with the identified URDF as its model
import dataclasses  # noqa: E402
from torque_control_sim.experiment import prepare_run  # noqa: E402


def tracking(scenario, friction=None):
    run = prepare_run("computed_torque", scenario, 10.0, friction=friction)
    try:
        return run.simulate().metrics.rms_error
    finally:
        run.close()


on_payload = scenarios.build_scenario("payload", robot)
identified = dataclasses.replace(on_payload, nominal=RobotModel.from_urdf(
    f"{out}/payload.urdf", list(model.joint_names)))
nominal_rms = tracking(scenarios.build_scenario("nominal", robot))
rows += [("computed torque RMS, nominal scenario", f"{nominal_rms:.3g} rad", ""),
         ("computed torque RMS, payload, URDF model", f"{tracking(on_payload):.3g} rad", ""),
         ("computed torque RMS, payload, identified URDF", f"{tracking(identified):.3g} rad",
          f"2 x {nominal_rms:.3g} rad")]
from torque_control.friction import JointFriction  # noqa: E402


def identified_friction(document):
    c = yaml.safe_load(open(document))["controller"]["ros__parameters"]
    return JointFriction(model.n, c["friction.viscous"], c["friction.coulomb"],
                         c["friction.smoothing"])


on_friction = scenarios.build_scenario("friction", robot)
rows += [("computed torque RMS, friction, no friction model", f"{tracking(on_friction):.3g} rad",
          ""),
         ("computed torque RMS, friction, identified friction.yaml",
          f"{tracking(on_friction, identified_friction(f'{out}/friction.yaml')):.3g} rad",
          f"2 x {nominal_rms:.3g} rad")]
both = scenarios.build_scenario("payload+friction", robot)
both_identified = dataclasses.replace(both, nominal=RobotModel.from_urdf(
    f"{out}/both.urdf", list(model.joint_names)))
rows += [("computed torque RMS, payload+friction, URDF model", f"{tracking(both):.3g} rad", ""),
         ("computed torque RMS, payload+friction, identified both.urdf + both.yaml",
          f"{tracking(both_identified, identified_friction(f'{out}/both.yaml')):.3g} rad",
          f"2 x {nominal_rms:.3g} rad")]
lines = [f"# Identification measured on {robot} (scripts/identify_figures.sh)", "",
         "| figure | measured | target |", "|---|---|---|"]
lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
open(f"{out}/summary.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
