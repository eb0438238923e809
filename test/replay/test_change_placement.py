"""The replay's change placement (recordings whose parameter changes come from
/parameter_events): the search tries the unchanged controller step by step and takes the
trial back (Controller.snapshot/restore) where the recorded command says the change acted."""

import os

import numpy as np
from torque_control_runs import offline_replay

FIXTURE = os.path.join(os.path.dirname(__file__), "..", "fixtures", "passivity_adaptive.mcap")
ACTED, RECEIVED = 700, 720  # the step the change acted at; where the recorder filed it
CHANGE = {"controller_type": "passivity"}


def recording_with_a_late_change():
    """The fixture as if CHANGE had acted at step ACTED and reached the recorder 20 steps
    later: its commands from ACTED on are the changed controller's."""
    rec = offline_replay.load(FIXTURE)
    rec.exact_changes = False
    steps = rec.steps
    c = offline_replay.build_controller(rec.model, rec.parameters)
    for k, step in enumerate(steps):
        for kind, payload, _ in step.events:
            if kind == "trajectory":
                offline_replay._set_trajectory(c, payload)
        if k == ACTED:
            c.apply(CHANGE)
        tau = c.compute(step.stamp_ns, step.q, step.v)
        if step.tau is not None:
            step.tau = tau
    steps[RECEIVED].events.append(("parameters", dict(CHANGE), None))
    return rec


def test_a_change_is_placed_where_it_acted_and_the_run_replays_exactly():
    rec = recording_with_a_late_change()
    changes = [offline_replay._Change(RECEIVED, dict(CHANGE))]
    tol = offline_replay.DEFAULT_TOLERANCE
    _, located = offline_replay._run(rec, rec.steps, rec.parameters, changes, tol, None, tol,
                                     False)
    assert located == [ACTED]
    result = offline_replay.replay(rec)
    assert result.compared > 1000 and np.max(result.deviation) <= tol
    # placed at the step it was filed (no search) it misses the 20 steps in between
    _, at_file = offline_replay._run(rec, rec.steps, rec.parameters, changes, None, None, tol,
                                     False)
    assert at_file == [RECEIVED]


def test_a_what_if_places_the_recorded_change_then_replays_the_override():
    rec = recording_with_a_late_change()
    same = offline_replay.replay(rec, overrides={"passivity_adaptive.kp": 50.0})
    plain = offline_replay.replay(rec)
    assert np.max(plain.deviation) <= offline_replay.DEFAULT_TOLERANCE
    # the override acts before the change (passivity_adaptive runs until ACTED)
    assert np.max(same.deviation) > 1e-3
