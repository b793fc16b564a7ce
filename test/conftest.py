"""Test-wide set-up: DDS isolated per run (localhost only, a random domain), fixtures for ROS tests."""

import os
import random
import sys
from pathlib import Path

import pytest

# Before anything imports rclpy: this run's processes see only each other.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 230))
os.environ.setdefault("PYTHONUNBUFFERED", "1")
# The test process's own participants use the profile the package's nodes load (config/fastdds_profiles.xml:
# quick heartbeats and announcements), unless the user set one: its nodes then find the same file here.
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE",
                      str(Path(__file__).resolve().parent.parent / "config" / "fastdds_profiles.xml"))

# A node's teardown that is still running half-way to its deadline writes its native stacks (gdb, if installed)
# to its log: where in the middleware a rare hang sits (io/node_support.py).
os.environ.setdefault("GYROPTO_TEARDOWN_GDB", "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _rclpy_context():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    if context.ok():
        rclpy.shutdown(context=context)


@pytest.fixture
def ros_context():
    """An rclpy context of its own for a test that makes nodes in the test process."""
    yield from _rclpy_context()


@pytest.fixture(scope="module")
def ros_module_context():
    """The same, shared by the tests of one module (for module-scoped process fixtures)."""
    yield from _rclpy_context()


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (``-n 2``, ``--dist loadgroup``, pytest.ini), every test that starts ROS processes runs
    on one worker, one after another, as without xdist: two ROS tests at once would share the two cores (each
    worker draws its own ROS_DOMAIN_ID above, which two workers could draw alike). The other tests run beside them
    on the other worker, a module at a time (module fixtures once)."""
    for item in items:
        group = "ros" if item.get_closest_marker("ros") else item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(group))
