"""Shared fixtures of the ROS tests: a DDS domain of this test session (local discovery only),
node processes started from the install tree and ended by pid at teardown, and an in-process
rclpy node spun by one executor in a background thread."""

from __future__ import annotations

import os
import threading

import pytest
from hypothesis import settings
from process_helpers import NodeProcesses, claim_ros_domain, end_leftovers, wait_for

# Fixed seeds: property tests draw the same examples on every run (CI is reproducible);
# HYPOTHESIS_PROFILE=explore draws new ones, for hunting bugs locally.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# Local discovery only, for this process and every child a test starts, whatever the shell
# says (scripts/env.sh keeps a user's ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET reaches other
# hosts, whose nodes a test must not see).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

# Every test that starts a ROS process or node asks for a DDS domain of its own: these
# fixtures (this file's and test/replay's). `make test-fast` runs the others (-m "not ros").
ROS_FIXTURES = {"ros_domain", "ros_env"}


def pytest_collection_modifyitems(items) -> None:
    for item in items:
        if ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope="session")
def ros_domain() -> str:
    """This session's ROS_DOMAIN_ID, set for the test process and every child."""
    domain = str(claim_ros_domain(1 + os.getpid() % 200))
    os.environ["ROS_DOMAIN_ID"] = domain
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain


@pytest.fixture(scope="module", autouse=True)
def no_process_outlives_its_module():
    """A module's processes end with it, even after a failed test (a bringup left running
    answered the next module's states: 9 errors there from 1 failure here)."""
    yield
    left = end_leftovers()
    if left:
        print(f"\nended {len(left)} process(es) the module left running: {left}")


@pytest.fixture(scope="module")
def node_processes(ros_domain, tmp_path_factory):
    procs = NodeProcesses(str(tmp_path_factory.mktemp("nodes")))
    yield procs
    procs.close()


class Inbox(list):
    """Received messages; `close()` ends the subscription."""

    def close(self) -> None:
        self.node.destroy_subscription(self.subscription)


class ProbeNode:
    """An rclpy node in its own context, spun in a thread; callbacks only append to lists."""

    def __init__(self, name: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from torque_control_ros.node_runtime import use_reader_profile

        use_reader_profile()  # as the nodes: a lagging probe keeps every message it is sent
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def collect(self, msg_type, topic: str, qos) -> "Inbox":
        """Every message received on `topic`, appended in arrival order."""
        inbox = Inbox()
        inbox.subscription = self.node.create_subscription(msg_type, topic, inbox.append, qos)
        inbox.node = self.node
        return inbox

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f"the answer of {name}")
        self.node.destroy_client(client)
        return future.result()

    wait_for = staticmethod(wait_for)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5.0)


@pytest.fixture(scope="module")
def probe(ros_domain, request):
    node = ProbeNode(f"probe_{request.module.__name__.rsplit('.', 1)[-1]}")
    yield node
    node.close()
