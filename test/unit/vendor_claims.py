"""docs/claims.md's section on the vendors' arms (`vendor_arms.py`): per arm, the claims of
the reference text on its own sized motion and payload (`claims.run_case` runs each, 10 s)."""

from __future__ import annotations

from vendor_arms import ARMS, LOCKED, model

SCENARIOS = ("nominal", "payload")
MODEL_BASED = ("computed_torque", "robust_inverse_dynamics", "adaptive_inverse_dynamics",
               "passivity", "passivity_robust", "passivity_adaptive")


def cases(case_type, law_names) -> list:
    return [case_type(a, s, law) for a in ARMS for s in SCENARIOS for law in law_names]


def sizes(arm: str) -> tuple[int, float, float]:
    """(joints, the standard motion's scale, the payload [kg]) of the arm."""
    from torque_control.trajectories import motion_scale
    from torque_control_sim.scenarios import payload_mass

    arm_model = model(arm)
    return arm_model.n, motion_scale(arm_model), payload_mass(arm_model)


def markdown(get, fmt, law_names) -> list[str]:
    """The section's lines; `get(arm, scenario, law)` a run's figures, `fmt` a number's."""
    lines = ["", "## Vendors' arms (example-robot-data, as shipped)", "",
             "Each arm on its own standard motion (scaled towards its rest pose where the "
             "exact torque would exceed 0.6 of its limits) and payload (3 kg, or half of what "
             "it holds statically). E0 = computed torque's RMS error on the payload. Claims: "
             "the model-based laws < 1e-3 rad on `nominal`; on `payload` the robust laws "
             "< E0/3 and the adaptive laws' final-20 % RMS < E0/10. Grippers and fingers "
             f"are locked ({', '.join(f'{a}: {j}' for a, js in LOCKED.items() for j in js)}):"
             " the payload hangs on the flange.", "",
             "| arm | maker | joints | motion scale | payload [kg] | worst nominal RMS "
             "[rad] | E0 [rad] | robust ID / passivity robust | adaptive ID / passivity "
             "adaptive (final) | clipped samples, nominal | runs |",
             "|---|---|---:|---:|---:|---:|---:|---|---|---:|---|"]
    for arm, (_, maker) in ARMS.items():
        n, scale, payload = sizes(arm)
        runs = [get(arm, s, law) for s in SCENARIOS for law in law_names]
        ran = sum("error" not in r for r in runs)
        nominal = [get(arm, "nominal", law) for law in MODEL_BASED]
        worst = max((r.get("rms", float("nan")) for r in nominal), default=float("nan"))
        e0 = get(arm, "payload", "computed_torque").get("rms", float("nan"))
        robust = [get(arm, "payload", law).get("rms") for law in
                  ("robust_inverse_dynamics", "passivity_robust")]
        adaptive = [get(arm, "payload", law).get("final") for law in
                    ("adaptive_inverse_dynamics", "passivity_adaptive")]
        clipped = sum(get(arm, "nominal", law).get("violations", 0) for law in law_names)

        def verdict(values, bound):
            return " / ".join(f"{fmt(v)} {'<' if v is not None and v < bound else '>='}"
                              for v in values) + f" {fmt(bound)}"

        lines.append(f"| {arm} | {maker} | {n} | {scale:.3g} | {payload:.3g} | {fmt(worst)} "
                     f"| {fmt(e0)} | {verdict(robust, e0 / 3)} | {verdict(adaptive, e0 / 10)} "
                     f"| {clipped} | {ran} of {len(runs)} |")
    return lines
