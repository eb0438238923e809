"""The fast CDR path (`cdr_decode`) decodes every per-step message of every fixture exactly as
mcap_ros2's public DecoderFactory does, field by field; and the reader uses it."""

import glob
import math
import os

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from torque_control_runs.cdr_decode import FastDecoders
from torque_control_runs.mcap_reader import McapRun

FIXTURES = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "fixtures",
                                         "*.mcap")))


def _fields(msg) -> dict:
    """A decoded message's fields: mcap_ros2's objects have __slots__, ours a __dict__."""
    names = getattr(type(msg), "__slots__", None) or list(vars(msg))
    return {name: getattr(msg, name) for name in names}


def assert_same(fast, reference, where: str) -> None:
    if isinstance(reference, (list, tuple)):
        assert isinstance(fast, list) and len(fast) == len(reference), where
        for k, (a, b) in enumerate(zip(fast, reference)):
            assert_same(a, b, f"{where}[{k}]")
    elif isinstance(reference, float):
        assert type(fast) is float and (fast == reference or math.isnan(fast)
                                        and math.isnan(reference)), where
    elif isinstance(reference, (int, str, bytes)):
        assert type(fast) is type(reference) and fast == reference, where
    else:
        expected = _fields(reference)
        assert type(fast).__name__ == type(reference).__name__, where
        assert set(_fields(fast)) == set(expected), where
        for name, value in expected.items():
            assert_same(getattr(fast, name), value, f"{where}.{name}")


@pytest.mark.parametrize("path", FIXTURES, ids=os.path.basename)
def test_fast_path_matches_mcap_ros2_on_every_message(path):
    fast = FastDecoders()
    checked = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, reference in reader.iter_decoded_messages():
            decode = fast.decoder_for(schema.name)
            if decode is None:
                continue
            assert_same(decode(message.data), reference, f"{channel.topic}#{message.sequence}")
            checked[schema.name] = checked.get(schema.name, 0) + 1
    assert set(checked) == {"sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"}
    assert min(checked.values()) > 1000  # 1500 steps: every state, command, error, ...


def test_fast_path_refuses_bytes_it_does_not_parse_whole():
    path = FIXTURES[0]
    run = McapRun(path)
    state = next(m for m in run.messages if m.topic == "/joint_states")
    decode = FastDecoders().decoder_for("sensor_msgs/msg/JointState")
    with pytest.raises((ValueError, IndexError)):
        decode(state.data + b"\0" * 8)  # bytes left over
    assert state.decode().name == decode(state.data).name  # the reader's path agrees
