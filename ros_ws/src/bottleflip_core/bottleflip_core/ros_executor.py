"""A multi-threaded rclpy executor that does not spin on work already handed out.

rclpy 7.1.6 (the Jazzy wheels used here) has the defect fixed upstream in
ros2/rclpy#1547: `MultiThreadedExecutor` submits a ready callback (a task) to
its thread pool and goes straight back to `wait_for_ready_callbacks`, which
yields every task that is not yet *executing* - including the one just
submitted, whose worker has not started yet (it waits for the GIL the spin
thread holds). The spin thread then loops, resubmitting the same task, until
the worker starts it. With /clock at 250 Hz and /joint_states at 100 Hz that
busy loop cost the executive 19 % of a core while idle, and more during a
throw, when the simulator runs faster than real time.

`SteadyMultiThreadedExecutor` waits (at most `HANDOFF_S`) until the worker
has picked the task up before it looks for more work; callbacks still run
concurrently on the pool (a long /throw callback in a reentrant group does not
block the subscriptions). Measured with the executive idle next to a running
stack (same machine, same minute): 19 % -> 10 % CPU.

This is the only module besides the node files and msg_conversions that
imports rclpy (tests/test_import_graph.py lists it).
"""
from __future__ import annotations

import threading

from rclpy.executors import (ConditionReachedException, ExternalShutdownException, MultiThreadedExecutor,
                             ShutdownException, TimeoutException)

HANDOFF_S = 0.1   # longest wait for a worker to start the task just submitted, s


class SteadyMultiThreadedExecutor(MultiThreadedExecutor):
    """MultiThreadedExecutor without the resubmission busy loop (see the module docstring)."""

    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False) -> None:
        try:
            handler, _entity, _node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException, ConditionReachedException):
            return
        started = threading.Event()

        def run():
            started.set()
            handler()

        self._executor.submit(run)
        self._futures.append(handler)
        started.wait(HANDOFF_S)
        for future in self._futures[:]:
            if future.done():
                self._futures.remove(future)
                future.result()   # raise any exception of a callback, as the base class does
