"""`torque-control identify` and `excitation` end to end: real PyBullet runs recorded to real
MCAP files (`sim --record`'s writer), identified against the simulator's known truth; every
bad-input class is one line and exit 2 (issue 23)."""

import json

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from torque_control import bounds
from torque_control.excitation import FourierExcitation, _coefficients
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_runs import params_file
from torque_control_runs.cli import main
from torque_control_runs.contract import COMMAND_TOPIC
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter
from torque_control_runs.sim_record import record_simulation
from torque_control_sim import scenarios
from torque_control_sim.effects import MeasurementNoise
from torque_control_sim.experiment import prepare_run

SECONDS = 4.0  # one period of a 3-harmonic series: short, still every parameter excited


def short_excitation(model, seed):
    x = np.random.default_rng(seed).standard_normal(2 * model.n * 2) * 0.15  # [rad/s]
    return FourierExcitation(scenarios.standard_sinusoid(model).q0,
                             *_coefficients(x, model.n, 3), SECONDS)


def record(path, scenario_name, motion, law="robust_inverse_dynamics", noise=None):
    """A `sim --record` file of `law` (robust ID tracks the payload it is told of: the wrist
    of passivity, designed for the bare arm, swings 0.7 rad off under 3 kg)."""
    scenario = scenarios.build_scenario(scenario_name, "iiwa")
    noise = None if noise is None else MeasurementNoise(scenario.nominal.n, *noise, seed=0)
    run = prepare_run(law, scenario, motion.duration, motion=motion, noise=noise)
    try:
        result = run.simulate()
    finally:
        run.close()
    record_simulation(str(path), result, run.law, run.trajectory, robot="iiwa",
                      scenario=scenario_name, seed=0, torque_limits=scenario.torque_limits)
    return str(path)


def without_commands(src, dst):
    run = McapRun(src)
    with McapRunWriter(str(dst)) as w:
        for name, record_ in run.metadata.items():
            w.add_metadata(name, record_)
        for m in run.messages:
            if m.topic != COMMAND_TOPIC:
                w.add_topic(m.topic, m.type)
                w.write_cdr(m.topic, m.data, m.log_time_ns)
    return str(dst)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("identify")
    model = RobotModel.from_urdf("iiwa")
    files = {"payload": record(d / "payload.mcap", "payload", short_excitation(model, 0)),
             "holdout": record(d / "holdout.mcap", "payload", short_excitation(model, 1)),
             # computed torque: robust ID told the friction's size commands a fast robust
             # term, and the fit's viscous b came out 16-24 % high on joints 1 and 3
             "friction": record(d / "friction.mcap", "friction", short_excitation(model, 2),
                                "computed_torque"),
             "rest": record(d / "rest.mcap", "nominal",
                            hold(scenarios.standard_sinusoid(model).q0, 1.0))}
    files["no_commands"] = without_commands(files["payload"], d / "no_commands.mcap")
    data = open(files["payload"], "rb").read()
    (d / "truncated.mcap").write_bytes(data[:int(0.8 * len(data))])
    files["truncated"] = str(d / "truncated.mcap")
    files["dir"] = str(d)
    return files


def one_line_exit_2(capsys, argv, expected):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(errors) == 1 and expected in errors[0], errors


def test_identify_finds_the_payload_of_the_simulated_truth(runs, capsys):
    out = f"{runs['dir']}/payload.yaml"
    assert main(["identify", runs["payload"], "--holdout", runs["holdout"],
                 "--identify", "payload", "--out", out]) == 0
    printed = capsys.readouterr().out
    assert "held-out torque RMS, identified / nominal" in printed
    document = yaml.safe_load(open(out))
    found = document["torque_control_identified"]["ros__parameters"]
    model = RobotModel.from_urdf("iiwa")
    mass = scenarios.payload_mass(model)
    assert_allclose(found["payload"]["mass"], mass, rtol=0.02)  # the 2 %
    assert_allclose(found["payload"]["com"], scenarios.PAYLOAD_COM, atol=0.005)  # 5 mm
    rms = found["torque_rms"]
    assert np.linalg.norm(rms["holdout_identified"]) <= 0.1 * np.linalg.norm(
        rms["holdout_nominal"])
    section = document["controller"]["ros__parameters"]
    assert_allclose(section["uncertainty.payload_com"], found["payload"]["com"])
    # a params file as rcl and `sim --params-file` read it
    assert set(params_file.read(out)) == {"controller", "torque_control_identified"}
    assert main(["sim", "--controller", "robust_inverse_dynamics", "--scenario", "payload",
                 "--duration", "0.01", "--params-file", out]) == 0
    # the edited URDF is the truth's dynamics (the payload a fixed link of its own)
    edited = RobotModel.from_urdf(found["urdf"])
    truth = model.with_payload(mass, scenarios.PAYLOAD_COM)
    q = scenarios.standard_sinusoid(model).q0
    assert_allclose(edited.gravity(q), truth.gravity(q), rtol=0.02, atol=0.02)


def test_identify_finds_the_friction_of_the_simulated_truth(runs, capsys):
    out = f"{runs['dir']}/friction.yaml"
    assert main(["identify", runs["friction"], "--identify", "friction", "--out", out]) == 0
    found = params_file.read(out)["torque_control_identified"]
    m_ref = bounds.reference_inertia(RobotModel.from_urdf("iiwa"))
    assert_allclose(found["friction.viscous"], scenarios.FRICTION_VISCOUS_RATE * m_ref,
                    rtol=0.05)
    assert_allclose(found["friction.coulomb"],
                    scenarios.FRICTION_COULOMB_ACCELERATION * m_ref, rtol=0.05)
    assert found["friction.smoothing"] == scenarios.FRICTION_SMOOTHING
    assert "zero-phase" in found["filter"]


def test_the_identified_friction_closes_the_loop(runs, capsys):
    """The YAML identify writes, read by `sim --params-file` on the friction plant: computed
    torque tracks within 2x its nominal-scenario RMS (issue 23 item 4)."""
    out = f"{runs['dir']}/friction_loop.yaml"
    assert main(["identify", runs["friction"], "--identify", "friction", "--out", out]) == 0
    capsys.readouterr()

    def rms(*args):
        assert main(["sim", "--controller", "computed_torque", "--duration", "2", "--json",
                     *args]) == 0
        return json.loads(capsys.readouterr().out)["rms_error"]

    nominal = rms("--scenario", "nominal")
    identified = rms("--scenario", "friction", "--params-file", out)
    assert identified <= 2.0 * nominal, (identified, nominal)
    assert rms("--scenario", "friction") > 10.0 * identified


NOISE = (1e-5, 1e-3)  # [rad, rad/s] the measurement noise


def test_with_measurement_noise_each_figure_stays_within_twice_its_bound(runs, capsys):
    """1e-5 rad on q, 1e-3 rad/s on v (the plant's noise): payload within 4 % and 10 mm,
    friction within 10 %, held-out torque RMS within 20 % of the nominal's."""
    d = runs["dir"]
    model = RobotModel.from_urdf("iiwa")
    payload = record(f"{d}/noisy_payload.mcap", "payload", short_excitation(model, 0),
                     noise=NOISE)
    holdout = record(f"{d}/noisy_holdout.mcap", "payload", short_excitation(model, 1),
                     noise=NOISE)
    friction = record(f"{d}/noisy_friction.mcap", "friction", short_excitation(model, 2),
                      "computed_torque", noise=NOISE)
    out = f"{d}/noisy_payload.yaml"
    assert main(["identify", payload, "--holdout", holdout, "--identify", "payload",
                 "--out", out]) == 0
    found = yaml.safe_load(open(out))["torque_control_identified"]["ros__parameters"]
    assert_allclose(found["payload"]["mass"], scenarios.payload_mass(model), rtol=0.04)
    assert_allclose(found["payload"]["com"], scenarios.PAYLOAD_COM, atol=0.010)
    rms = found["torque_rms"]
    assert np.linalg.norm(rms["holdout_identified"]) <= 0.2 * np.linalg.norm(
        rms["holdout_nominal"])
    out = f"{d}/noisy_friction.yaml"
    assert main(["identify", friction, "--identify", "friction", "--out", out]) == 0
    found = params_file.read(out)["torque_control_identified"]
    m_ref = bounds.reference_inertia(model)
    assert_allclose(found["friction.viscous"], scenarios.FRICTION_VISCOUS_RATE * m_ref,
                    rtol=0.10)
    assert_allclose(found["friction.coulomb"],
                    scenarios.FRICTION_COULOMB_ACCELERATION * m_ref, rtol=0.10)


def test_identify_links_writes_a_urdf_with_the_truths_dynamics(runs, capsys):
    out = f"{runs['dir']}/links.yaml"
    assert main(["identify", runs["payload"], "--identify", "links", "--out", out]) == 0
    found = params_file.read(out)["torque_control_identified"]
    edited = RobotModel.from_urdf(found["urdf"])
    model = RobotModel.from_urdf("iiwa")
    truth = model.with_payload(scenarios.payload_mass(model), scenarios.PAYLOAD_COM)
    motion = short_excitation(model, 0)  # the recorded motion: what the data determine
    for t in np.linspace(0.5, SECONDS - 0.5, 5):
        q, v, a = motion.sample(t)
        assert_allclose(edited.inverse_dynamics(q, v, a), truth.inverse_dynamics(q, v, a),
                        rtol=0.03, atol=0.05)


def test_the_effort_field_gives_the_commands_fit(runs, capsys):
    """The plant's effort of a state is the clipped command of the step before it: the same
    torques, so the same payload (up to the one step the last state lacks)."""
    found = {}
    for source in ("command", "effort"):
        out = f"{runs['dir']}/{source}.yaml"
        assert main(["identify", runs["payload"], "--identify", "payload", "--torque", source,
                     "--out", out]) == 0
        found[source] = params_file.read(out)["torque_control_identified"]
    assert_allclose(found["effort"]["payload.mass"], found["command"]["payload.mass"],
                    rtol=1e-4)
    assert_allclose(found["effort"]["payload.com"], found["command"]["payload.com"], atol=1e-5)


def test_a_truncated_recording_is_used_as_far_as_readable(runs, capsys):
    assert main(["identify", runs["truncated"], "--identify", "payload",
                 "--out", f"{runs['dir']}/truncated.yaml"]) == 0
    assert "is truncated: used its" in capsys.readouterr().err


@pytest.mark.parametrize("argv, expected", [
    (["identify", "{rest}", "--out", "{dir}/x.yaml"], "do not excite the identified parameters"),
    (["identify", "{no_commands}", "--out", "{dir}/x.yaml"], "no command recorded"),
    (["identify", "{payload}", "--robot", "panda", "--out", "{dir}/x.yaml"],
     "does not match --robot"),
    (["identify", "{payload}", "--identify", "payload,links", "--out", "{dir}/x.yaml"],
     "not separable"),
    (["identify", "{payload}", "--identify", "mass", "--out", "{dir}/x.yaml"],
     "argument --identify: unknown 'mass'"),
    (["identify", "{payload}", "--cutoff", "600", "--out", "{dir}/x.yaml"],
     "filter cutoff must be in (0, 500) Hz"),
    (["identify", "{dir}/missing.mcap", "--out", "{dir}/x.yaml"], "no such file"),
    (["identify", "{payload}", "--torque", "current", "--out", "{dir}/x.yaml"],
     "argument --torque: unknown torque source 'current'"),
    (["identify", "{payload}", "--out", "{dir}/no/such/x.yaml"], "does not exist"),
], ids=["no motion", "no commands", "robot mismatch", "payload and links", "unknown mode",
        "cutoff", "missing file", "torque source", "output directory"])
def test_identify_bad_input_is_one_line_and_exit_2(runs, capsys, argv, expected):
    one_line_exit_2(capsys, [a.format(**runs) for a in argv], expected)


@pytest.mark.parametrize("argv, expected", [
    (["excitation", "--duration", "25", "--period", "10", "--out", "{dir}/e.yaml"],
     "must be a whole number of --period"),
    (["excitation", "--out", "{dir}/e.txt"], "expected a .yaml file"),
    (["excitation", "--harmonics", "1", "--out", "{dir}/e.yaml"],
     "argument --harmonics: expected an integer in [2, 20]"),
    (["excitation", "--margin", "0", "--out", "{dir}/e.yaml"], "argument --margin"),
])
def test_excitation_bad_input_is_one_line_and_exit_2(runs, capsys, argv, expected):
    one_line_exit_2(capsys, [a.format(**runs) for a in argv], expected)


def test_sim_refuses_an_excitation_for_another_robot(runs, capsys, tmp_path):
    path = tmp_path / "other.yaml"
    model = RobotModel.from_urdf("iiwa")
    path.write_text(yaml.safe_dump(dict(short_excitation(model, 0).as_dict(),
                                        joints=["a", "b"])))
    one_line_exit_2(capsys, ["sim", "--controller", "pd_gravity", "--excitation", str(path),
                             "--duration", "0.01"], "excitation for joints ['a', 'b']")
