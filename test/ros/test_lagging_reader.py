"""A subscriber whose executor stalls keeps every sample it was sent, up to its QoS depth:
Fast DDS caps a reader's history at 5000 samples (its default resource limits) whatever
depth the QoS asks for, and the project's default reader profile
(`node_runtime.use_reader_profile`, config/fastdds_readers.xml) lifts the cap. Without it, a
reader 8 s behind a 1 kHz stream lost 4225 of 15000 samples; the recorder (depth 10000) and
the tests' probe (depth 100000) are such readers on a loaded machine.

Real processes over real DDS: the burst publisher (test/replay, the nodes' publisher QoS:
reliable, 5 s of history at 1 kHz) sends STEPS steps on the recorder's topics while the
probe's executor is held in its first callback until the publisher is done (and has had
every sample acknowledged, as the nodes do on their way out)."""

import os
import subprocess
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray
from ros_testing import EVERY_MESSAGE
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

STEPS = 8000  # per topic: past Fast DDS's default cap of 5000 samples
# The nodes' rate: their writers keep 5 s of it (PUBLISH_QOS), which a sample the transport
# dropped needs to be re-sent on the 3 s heartbeat. At 4 kHz (1.25 s kept), on a machine
# running 2.7x slower than usual, 3 runs of 3 lost 300-4500 samples on some topics.
RATE = 1000  # [Hz]
PUBLISHER = os.path.join(os.path.dirname(__file__), "..", "replay", "burst_publisher.py")
TOPICS = {"/joint_states": JointState, "/controller/commands": Float64MultiArray,
          "/controller/reference": JointState, "/controller/tracking_error": Float64MultiArray,
          "/controller/parameter_estimates": Float64MultiArray}


def test_a_stalled_reader_gets_every_sample_past_fast_dds_default_cap(probe):
    assert os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "").endswith(
        "fastdds_readers.xml"), "the probe did not load the project's reader profile"
    released = threading.Event()

    def stall_once(_msg) -> None:  # the executor's thread: every topic waits behind it
        released.wait(120.0)

    inboxes = {t: probe.collect(cls, t, EVERY_MESSAGE) for t, cls in TOPICS.items()}
    stalled = probe.node.create_subscription(JointState, "/joint_states", stall_once,
                                             EVERY_MESSAGE)
    # the burst publisher starts once all its topics are subscribed, /diagnostics too
    diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
    publisher = subprocess.Popen([sys.executable, PUBLISHER, str(STEPS), str(RATE)],
                                 stdout=subprocess.PIPE, text=True, env=os.environ.copy())
    try:
        out, _ = publisher.communicate(timeout=120)
    finally:
        released.set()
        publisher.kill()
    assert publisher.returncode == 0
    published = {line.split()[1]: int(line.split()[2]) for line in out.splitlines()
                 if line.startswith("published ")}
    try:
        probe.wait_for(lambda: all(len(inboxes[t]) >= STEPS for t in TOPICS), 30.0,
                       "every sample of the burst")
    except AssertionError:
        pass  # some were lost: printed and asserted below
    probe.node.destroy_subscription(stalled)
    for inbox in (*inboxes.values(), diagnostics):
        inbox.close()
    received = {t: len(inbox) for t, inbox in inboxes.items()}
    print(f"\nheld reader: received {received} of {STEPS} per topic")
    assert all(published[t] == STEPS for t in TOPICS), published
    assert received == dict.fromkeys(TOPICS, STEPS)
