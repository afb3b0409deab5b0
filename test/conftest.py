"""Test isolation for graph tests (a fresh ROS_DOMAIN_ID per session, ROS_LOG_DIR in a
temp dir, localhost-only discovery as a launched run has it, a per-test rclpy Context)."""

import os
import tempfile

import pytest

_LOG_DIR = tempfile.mkdtemp(prefix="spas-test-roslog-")
_DOMAIN = None


def pytest_configure(config):
    """Set the ROS environment before any test imports rclpy."""
    global _DOMAIN
    os.environ["ROS_LOG_DIR"] = _LOG_DIR
    # the transport and discovery of a launched run (config/fastdds.xml: loopback UDP, fast
    # announcements), so the tests' own nodes discover and are discovered as the run's do
    from spas_control.launch.supervisor import dds_environment

    os.environ.update(dds_environment(network=False))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    try:
        import domain_coordinator

        _DOMAIN = domain_coordinator.domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN.__enter__())
    except ImportError:  # pragma: no cover - the venv always has it
        os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))


def pytest_unconfigure(config):
    if _DOMAIN is not None:
        _DOMAIN.__exit__(None, None, None)


@pytest.fixture
def ros_context():
    """A fresh rclpy Context for one test, shut down afterwards."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
