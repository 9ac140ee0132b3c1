"""Ctrl-C for nodes started in the background.

A shell starts a background job (`cmd &`, as scripts/start_all.sh does) with
SIGINT ignored, and Python then installs no handler of its own: a later
`kill -INT` (start_all.sh's stop, a test's stop) reached only rclpy's signal
handler, which shuts the context down and lets a running callback finish (the
planner exited after its IPOPT solve, 5.4 s in CI; the bag player's publish
raced the shutdown: "publisher's context is invalid"). No ROS import.
"""
from __future__ import annotations

import signal


def keyboard_interrupt_on_sigint() -> None:
    """Make SIGINT raise KeyboardInterrupt in the main thread, also when the
    process was started with it ignored. Call before rclpy.init."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
