"""pytest fixtures for the integration tests (tests/)."""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from harness import RosTestEnv  # noqa: E402


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, 'rep_' + rep.when, rep)


@pytest.fixture
def ros(request, tmp_path):
    """A private ROS domain for one test; node processes are stopped by PID at
    the end, and their logs are printed when the test failed."""
    env = RosTestEnv(str(tmp_path / 'logs'))
    yield env
    failed = any(getattr(request.node, f'rep_{w}', None) is not None and
                 getattr(request.node, f'rep_{w}').failed for w in ('setup', 'call'))
    logs = env.logs() if failed else ''
    env.close()
    if failed and logs:
        sys.stderr.write(f'\n----- node logs of {request.node.name} -----\n{logs}\n')


@pytest.fixture(scope='module')
def ros_module(request, tmp_path_factory):
    """Like `ros`, shared by the tests of one module (for expensive stacks)."""
    env = RosTestEnv(str(tmp_path_factory.mktemp('logs')))
    yield env
    logs = env.logs()
    env.close()
    if request.session.testsfailed:
        sys.stderr.write(f'\n----- node logs of {request.module.__name__} -----\n{logs}\n')
