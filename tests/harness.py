"""Integration-test harness: real node processes on a private ROS domain.

`RosTestEnv` starts node processes with a fresh ROS_DOMAIN_ID (shared-memory
transport only), waits until they are ready by looking for their services or
topics (never a fixed sleep), stops them by PID when the test ends - also when
it fails - and keeps their logs so a failing test can show them. Before a
test's first process it removes the shared-memory files of dead Fast DDS
participants (`clean_stale_shm`).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROS2 = os.path.join(ROOT, 'scripts', 'bin', 'ros2')


def clean_stale_shm() -> str:
    """Remove the /dev/shm port and segment files of Fast DDS participants
    whose process is dead (`fastdds shm clean`: a file is stale when nobody
    holds its lock, so live participants of any domain keep theirs). Nodes a
    test SIGKILLs leave them behind; after ~1600 of them (one suite run with
    the fault tests, a few times over) new nodes came up but were never
    discovered. Returns the tool's summary ('' when it is not installed)."""
    try:
        out = subprocess.run(['fastdds', 'shm', 'clean'], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return ''
    return out.stdout


def _domain_id_for(seed: int) -> int:
    # 1..100 are left to users; tests take 101..230, spread by pid and a counter.
    return 101 + (seed % 130)


_counter = [0]


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log_path: str
    cmd: list = field(default_factory=list)
    stopped: bool = False     # stopped on purpose by the test (not a crash)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self, tail_lines: int = 80) -> str:
        try:
            with open(self.log_path, errors='replace') as f:
                lines = f.readlines()
        except OSError:
            return ''
        return ''.join(lines[-tail_lines:])


class RosTestEnv:
    """One test's ROS world: a domain id, its processes and an rclpy node."""

    def __init__(self, log_dir: str, domain_id: int | None = None):
        _counter[0] += 1
        self.domain_id = domain_id if domain_id is not None else _domain_id_for(os.getpid() * 7 + _counter[0])
        self.log_dir = log_dir
        os.makedirs(log_dir, exist_ok=True)
        self.env = dict(os.environ)
        self.env.update({
            'ROS_DOMAIN_ID': str(self.domain_id),
            'FASTDDS_BUILTIN_TRANSPORTS': 'SHM',
            'RMW_IMPLEMENTATION': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp'),
            'PYTHONUNBUFFERED': '1',
        })
        self.procs: list[Proc] = []
        self._shm_cleaned = False
        self._rclpy = None
        self._context = None
        self._node = None

    # ---- processes -------------------------------------------------------
    def start(self, name: str, cmd: list, extra_env: dict | None = None) -> Proc:
        """Start a node process (its own process group) logging to a file."""
        if not self._shm_cleaned:
            clean_stale_shm()
            self._shm_cleaned = True
        env = dict(self.env)
        if extra_env:
            env.update(extra_env)
        log_path = os.path.join(self.log_dir, f'{name}.log')
        logf = open(log_path, 'w')
        popen = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env,
                                 cwd=ROOT, start_new_session=True)
        logf.close()
        proc = Proc(name, popen, log_path, list(cmd))
        self.procs.append(proc)
        return proc

    def start_node(self, package: str, executable: str, params: dict | None = None,
                   name: str | None = None, extra_env: dict | None = None) -> Proc:
        """Start `ros2 run package executable --ros-args -p k:=v ...`."""
        exe = self.find_executable(package, executable)
        cmd = [exe, '--ros-args']
        for k, v in (params or {}).items():
            if isinstance(v, bool):
                v = 'true' if v else 'false'
            cmd += ['-p', f'{k}:={v}']
        return self.start(name or executable, cmd, extra_env)

    def start_system(self) -> None:
        """The four nodes of a whole throw (sim, perception, planner, executive),
        as start_all.sh runs them; the caller waits for what it needs."""
        self.start_node('bottleflip_sim', 'bottleflip_sim', name='sim')
        for pkg, exe, name in (('bottleflip_perception', 'perception_node', 'perception'),
                               ('bottleflip_planner', 'planner_node', 'planner'),
                               ('bottleflip_executive', 'executive_node', 'executive')):
            self.start_node(pkg, exe, {'use_sim_time': True}, name=name)

    @staticmethod
    def find_executable(package: str, executable: str) -> str:
        for pre in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
            exe = os.path.join(pre, 'lib', package, executable)
            if os.path.isfile(exe):
                return exe
        raise FileNotFoundError(f'{package}/{executable} not installed (run scripts/setup.sh)')

    def stop(self, proc: Proc, timeout: float = 8.0) -> int | None:
        """Ctrl-C the process (SIGINT), then SIGTERM, then SIGKILL; by its PID/group."""
        proc.stopped = True
        if proc.alive():
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                try:
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    proc.popen.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        return proc.popen.poll()

    def stop_all(self):
        for p in reversed(self.procs):
            self.stop(p)

    def logs(self) -> str:
        return '\n'.join(f'===== {p.name} (pid {p.pid}, rc {p.popen.poll()}) =====\n{p.log()}'
                         for p in self.procs)

    # ---- an rclpy node of the test, on the same domain -------------------
    @property
    def node(self):
        if self._node is None:
            import rclpy
            from rclpy.context import Context
            self._rclpy = rclpy
            self._context = Context()
            rclpy.init(context=self._context, domain_id=self.domain_id)
            self._node = rclpy.create_node(f'test_harness_{os.getpid()}', context=self._context)
        return self._node

    def spin_for(self, seconds: float):
        import rclpy
        ex = rclpy.executors.SingleThreadedExecutor(context=self._context)
        ex.add_node(self.node)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        ex.remove_node(self.node)

    def _check_alive(self, what: str):
        for p in self.procs:
            if not p.stopped and not p.alive():
                raise RuntimeError(f'{p.name} exited (rc {p.popen.poll()}) while waiting for {what}:\n{p.log()}')

    def wait_for_service(self, name: str, timeout: float = 30.0):
        """Wait for a *server* of `name` (a listed service may be only a client's)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.node.count_services(name) > 0:
                return True
            self._check_alive(f'service {name}')
            self.spin_for(0.1)
        raise TimeoutError(f'service {name} did not appear within {timeout} s\n{self.logs()}')

    def wait_for_topic(self, name: str, timeout: float = 30.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for n, types in self.node.get_topic_names_and_types():
                if n == name and self.node.count_publishers(name) > 0:
                    return types[0]
            self._check_alive(f'topic {name}')
            self.spin_for(0.1)
        raise TimeoutError(f'topic {name} got no publisher within {timeout} s\n{self.logs()}')

    def call(self, srv_type, name: str, request, timeout: float = 60.0):
        """Call a service from the test node; returns the response."""
        import rclpy
        cli = self.node.create_client(srv_type, name)
        try:
            if not cli.wait_for_service(timeout_sec=min(timeout, 30.0)):
                raise TimeoutError(f'service {name} not available')
            fut = cli.call_async(request)
            ex = rclpy.executors.SingleThreadedExecutor(context=self._context)
            ex.add_node(self.node)
            end = time.monotonic() + timeout
            while not fut.done():
                ex.spin_once(timeout_sec=0.05)
                if time.monotonic() > end:
                    raise TimeoutError(f'no response from {name} within {timeout} s\n{self.logs()}')
            ex.remove_node(self.node)
            return fut.result()
        finally:
            self.node.destroy_client(cli)

    def collect(self, msg_type, topic: str, count: int = 1, timeout: float = 20.0, qos=None):
        """Receive `count` messages on a topic."""
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        got = []
        sub = self.node.create_subscription(msg_type, topic, got.append, qos or qos_profile_sensor_data)
        ex = rclpy.executors.SingleThreadedExecutor(context=self._context)
        ex.add_node(self.node)
        end = time.monotonic() + timeout
        try:
            while len(got) < count and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
        finally:
            ex.remove_node(self.node)
            self.node.destroy_subscription(sub)
        if len(got) < count:
            raise TimeoutError(f'got {len(got)}/{count} messages on {topic} in {timeout} s\n{self.logs()}')
        return got

    # ---- the ros2 command -----------------------------------------------
    def ros2(self, *args, timeout: float = 60.0, input: str | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([ROS2, *args], env=self.env, capture_output=True, text=True,
                              timeout=timeout, input=input, cwd=ROOT)

    def close(self):
        self.stop_all()
        if self._node is not None:
            try:
                self._node.destroy_node()
                self._rclpy.shutdown(context=self._context)
            except Exception:  # noqa: BLE001 - teardown best effort
                pass
            self._node = None


def udp_sockets_of(pid: int) -> list[str]:
    """UDP sockets (IPv4/IPv6) a process holds, as 'proto local_address' strings."""
    inodes = set()
    fd_dir = f'/proc/{pid}/fd'
    for fd in os.listdir(fd_dir):
        try:
            target = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    found = []
    for proto in ('udp', 'udp6'):
        try:
            with open(f'/proc/{pid}/net/{proto}') as f:
                next(f)
                for line in f:
                    cols = line.split()
                    if cols[9] in inodes:
                        found.append(f'{proto} {cols[1]}')
        except OSError:
            continue
    return found


def python_exe() -> str:
    return sys.executable
