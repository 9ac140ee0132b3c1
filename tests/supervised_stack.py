"""The whole stack under scripts/start_all.sh, driven from a test or a script.

`SupervisedStack` starts start_all.sh on a private ROS domain (through
harness.RosTestEnv, so it is stopped by its process group also when a test
fails), reads the node PIDs and the supervisor's restart lines from its
output, calls /throw asynchronously while watching /executive/phase (to kill a
node by PID at a chosen phase and time the answer), and reads each node's
resident memory. Used by tests/test_fault_tolerance.py, bench/fault_ros.py
and bench/soak_ros.py.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field

from harness import ROOT, RosTestEnv

NODES = ('sim', 'perception', 'planner', 'executive', 'viz')   # what start_all.sh starts by default
_STARTED = re.compile(r'\[start_all\] (\w+) started \(pid (\d+)')
_EXEC_WITH_SIGINT = ('import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); '
                     'os.execvp(sys.argv[1], sys.argv[1:])')


def _past(phase: str, limit: str) -> bool:
    """`phase` comes after `limit` in a throw (the executive's phase order)."""
    from bottleflip_executive.throw_sequence import PHASES
    order = PHASES + ['idle']
    return order.index(phase) > order.index(limit) if phase in order and limit in order else False


@dataclass
class ThrowResult:
    response: object = None
    wall_s: float = 0.0                 # /throw call to answer, s
    phases: list = field(default_factory=list)
    killed: str = ''                    # node killed during the throw ('' = none)
    killed_pid: int = 0
    kill_to_answer_s: float = float('nan')


class SupervisedStack:
    def __init__(self, log_dir: str, max_restarts: int = 3, timeout_s: float = 400.0, extra_args=(),
                 extra_env: dict | None = None):
        self.env = RosTestEnv(log_dir)
        self.log_dir = log_dir
        # Ctrl-C restored to its default first: a shell cannot trap a signal ignored when it started
        # (as in a background job), and start_all.sh's Ctrl-C trap is what stops it cleanly.
        cmd = [sys.executable, '-c', _EXEC_WITH_SIGINT,
               'bash', os.path.join(ROOT, 'scripts', 'start_all.sh'), '--log-dir', os.path.join(log_dir, 'nodes'),
               '--max-restarts', str(max_restarts), '--timeout', str(int(timeout_s)), *extra_args]
        self.proc = self.env.start('start_all', cmd, extra_env=extra_env)
        self._phases = []
        self._phase_sub = None

    # ---- start_all's output ---------------------------------------------
    def output(self) -> str:
        with open(self.proc.log_path, errors='replace') as f:
            return f.read()

    def wait_output(self, pattern: str, timeout: float, count: int = 1) -> str:
        """Wait until `pattern` (regex) occurs `count` times in start_all's output."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            out = self.output()
            if len(re.findall(pattern, out)) >= count:
                return out
            if not self.proc.alive():
                raise RuntimeError(f'start_all.sh exited (rc {self.proc.popen.poll()}) waiting for '
                                   f'{pattern!r}:\n{out}\n{self.node_logs()}')
            time.sleep(0.2)
        raise TimeoutError(f'no {pattern!r} x{count} in start_all.sh output within {timeout} s:\n'
                           f'{self.output()}\n{self.node_logs()}')

    def wait_ready(self, timeout: float = 400.0):
        self.wait_output(r'\[start_all\] all nodes ready', timeout)

    def pids(self) -> dict:
        """name -> PID of its latest start."""
        return {m.group(1): int(m.group(2)) for m in _STARTED.finditer(self.output())}

    def node_logs(self, tail: int = 40) -> str:
        out = []
        for n in NODES:
            path = os.path.join(self.log_dir, 'nodes', f'{n}.log')
            try:
                with open(path, errors='replace') as f:
                    out.append(f'===== {n} =====\n' + ''.join(f.readlines()[-tail:]))
            except OSError:
                pass
        return '\n'.join(out)

    # ---- throws ----------------------------------------------------------
    def _executor(self):
        import rclpy
        ex = rclpy.executors.SingleThreadedExecutor(context=self.env.node.context)
        ex.add_node(self.env.node)
        return ex

    def _watch_phase(self):
        if self._phase_sub is None:
            from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
            from std_msgs.msg import String
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self._phase_sub = self.env.node.create_subscription(
                String, '/executive/phase', lambda m: self._phases.append(m.data), latched)

    def throw(self, seed: int = 0, randomize: bool = False, kill: str = '', at_phase: str = '',
              before_phase: str = '', timeout: float = 400.0) -> ThrowResult:
        """One /throw; with `kill`, SIGKILL that node as soon as /executive/phase
        says `at_phase`. With `before_phase`, only while the throw has not yet
        reached that phase's end: every phase message that arrived is taken in
        first, and when the latest is past `before_phase` (a loaded machine
        delivered 'reset' after the throw had left 'perceive') nothing is killed
        and res.killed stays '' (the caller throws again). Returns the answer,
        the phases seen and the times."""
        from bottleflip_interfaces.srv import Throw
        self._watch_phase()
        ex = self._executor()
        try:
            cli = self.env.node.create_client(Throw, '/throw')
            if not cli.wait_for_service(timeout_sec=30.0):
                raise TimeoutError('/throw not available')
            req = Throw.Request()
            req.reset_scene, req.randomize_bottle, req.seed = True, bool(randomize), int(seed)
            res = ThrowResult()
            # the latched 'idle' of the previous throw may still arrive: collect from a clean list
            ex.spin_once(timeout_sec=0.05)
            self._phases.clear()
            t0 = time.monotonic()
            fut = cli.call_async(req)
            t_kill, late = None, False
            end = t0 + timeout
            while not fut.done():
                ex.spin_once(timeout_sec=0.02)
                if kill and t_kill is None and not late and at_phase in self._phases:
                    for _ in range(20):              # take in what is queued: the latest phase decides
                        ex.spin_once(timeout_sec=0.0)
                    if before_phase and _past(self._phases[-1], before_phase):
                        late = True
                        continue
                    res.killed, res.killed_pid = kill, self.pids()[kill]
                    os.kill(res.killed_pid, signal.SIGKILL)
                    t_kill = time.monotonic()
                if time.monotonic() > end:
                    raise TimeoutError(f'/throw not answered within {timeout} s (phases {self._phases})\n'
                                       f'{self.output()}\n{self.node_logs()}')
            t1 = time.monotonic()
            res.response, res.wall_s, res.phases = fut.result(), t1 - t0, list(self._phases)
            if t_kill is not None:
                res.kill_to_answer_s = t1 - t_kill
            self.env.node.destroy_client(cli)
            return res
        finally:
            ex.remove_node(self.env.node)

    # ---- memory ----------------------------------------------------------
    def rss_mb(self) -> dict:
        """name -> resident memory (MB) of its current process."""
        out = {}
        for name, pid in self.pids().items():
            try:
                with open(f'/proc/{pid}/status') as f:
                    kb = next(int(line.split()[1]) for line in f if line.startswith('VmRSS:'))
                out[name] = kb / 1024.0
            except (OSError, StopIteration):
                out[name] = float('nan')
        return out

    def close(self):
        self.env.close()
