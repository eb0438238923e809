"""Every field of a report's summary comes from what the file holds, or says unknown: a
bringup recording (the recorder's run description, without a scenario, and the plant's
recorded parameters) reports the plant's scenario; a file without run description, versions
or plant parameters says unknown for each."""

import os

from torque_control_runs import report, run_info
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter

FIXTURE = os.path.join(os.path.dirname(__file__), "..", "fixtures", "pd_gravity.mcap")


def _copy(dst: str, metadata: dict) -> str:
    """The fixture's messages and controller parameters, with `metadata` for the rest
    (a record set to None is left out)."""
    run = McapRun(FIXTURE)
    with McapRunWriter(dst) as w:
        records = {k: v for k, v in run.metadata.items() if k != "rosbag2"}
        for record, data in {**records, **metadata}.items():
            if data is not None:
                w.add_metadata(record, data)
        for topic, msg_type in run.types.items():
            w.add_topic(topic, msg_type)
        for m in run.messages:
            w.write_cdr(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    return dst


def _summary(path: str) -> str:
    data, _ = report.read(path)
    return report.summary(data, None, [])


def test_a_bringup_recording_reports_the_plants_scenario(tmp_path):
    plant = run_info.parameters_record({"scenario": "payload", "dt": 0.001, "seed": 0}, 0)
    path = _copy(str(tmp_path / "bringup.mcap"), {
        run_info.RUN: {"recorded_by": "recorder node", "log_time": "stamps"},
        run_info.PARAMETERS + "plant": plant})
    text = _summary(path)
    assert "scenario payload" in text and "- recorded by: recorder node" in text


def test_what_the_file_does_not_hold_is_unknown(tmp_path):
    path = _copy(str(tmp_path / "bare.mcap"), {run_info.RUN: None, run_info.VERSIONS: None})
    text = _summary(path)
    assert "- recorded by: unknown" in text and "scenario unknown" in text
    assert "- versions: unknown" in text
    assert "controller loop time: mean unknown ms, max unknown ms" in text  # no diagnostics


def test_the_run_description_is_read_first():
    assert "scenario inertia_error" in _summary(FIXTURE)  # sim --record's fixture
