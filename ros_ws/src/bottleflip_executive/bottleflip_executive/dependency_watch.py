"""Which of the executive's dependencies (sim, perception, planner) are alive.

Fed by the liveliness events of the nodes' alive topics
(bottleflip_core.liveliness: a killed node is noticed ~1 s after its death,
where the ROS graph takes 20 s). The ROS backend asks it, while it waits for
an answer, whether the node it waits on is still there, and fails the phase
at once naming the node instead of waiting for a time-out. No ROS import.

States of one dependency: never seen (not monitored: the node may run
without an alive topic, the backend then only has its time-outs), alive, or
lost since t. A loss shorter than `grace_s` is tolerated (a process stalled
for a moment); a node lost for longer is declared dead. `losses` counts the
alive -> lost transitions, `deaths` the losses that were deaths: lost for
the grace or more, or back through a *new* writer while the old one is still
known as not alive (not_alive_count > 0 and the event did not move a writer
out of not-alive, not_alive_count_change >= 0: a restarted process, which can
be back in 1-2 s, before the grace ends). A restarted node's old writer stays
counted in not_alive_count for a while, so a later short lapse of the *new*
writer (not_alive_count_change -1 on its return) is a flap, not a death: CI
failed a throw on exactly that ("sim node restarted during the throw" 1 s
after perception, not the sim, was killed). A simulator dead and back has lost its
scene and a request in flight to a dead process is lost; one whose
liveliness lapsed for 0.2 s under load (same writer back, not_alive_count 0;
seen in a soak: 0.1-0.3 s lapses of a live simulator) has lost nothing.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S

GRACE_S = 1.5   # a lost liveliness must stay lost this long (s) before the node counts as dead


@dataclass
class DependencyStatus:
    name: str
    seen: bool = False        # alive at least once since the executive started
    alive: bool = False
    since: float = 0.0        # monotonic time of the last change, s
    losses: int = 0           # alive -> lost transitions so far
    deaths: int = 0           # ended losses that lasted grace_s or more


class DependencyWatch:
    """Thread-safe: events arrive on the executor's threads, questions from the throw's."""

    def __init__(self, names=tuple(ALIVE_TOPICS), grace_s: float = GRACE_S,
                 clock: Callable[[], float] = time.monotonic):
        self.grace_s = float(grace_s)
        self.clock = clock
        self._lock = threading.Condition()
        self._st = {n: DependencyStatus(n) for n in names}

    @staticmethod
    def topic(name: str) -> str:
        return '/' + ALIVE_TOPICS.get(name, f'{name}/alive')

    def on_liveliness(self, name: str, alive_count: int, not_alive_count: int = 0,
                      not_alive_count_change: int = 0) -> str | None:
        """A liveliness-changed event of `name`'s alive topic (alive_count
        writers alive, not_alive_count known but lapsed). Returns 'lost',
        'back' (alive again after a loss), 'up' (first seen), 'restarted' (one
        event for both: the old writer lapsed as the new one came) or None."""
        alive = int(alive_count) > 0
        with self._lock:
            s = self._st.setdefault(name, DependencyStatus(name))
            if alive and s.alive and int(not_alive_count_change) > 0:
                s.losses += 1
                s.deaths += 1
                s.since = self.clock()
                self._lock.notify_all()
                return 'restarted'
            if alive == s.alive:
                return None
            now = self.clock()
            # back through a new writer while a lapsed one is still known (a replaced process), unless the
            # writer that came back is the lapsed one itself (it moves from not-alive to alive: change < 0)
            replaced = int(not_alive_count) > 0 and int(not_alive_count_change) >= 0
            if alive and s.seen and (now - s.since >= self.grace_s or replaced):
                s.deaths += 1
            s.alive, s.since = alive, now
            self._lock.notify_all()
            if not alive:
                s.losses += 1
                return 'lost'
            change = 'back' if s.seen else 'up'
            s.seen = True
            return change

    def status(self, name: str) -> DependencyStatus:
        with self._lock:
            s = self._st.setdefault(name, DependencyStatus(name))
            return DependencyStatus(s.name, s.seen, s.alive, s.since, s.losses, s.deaths)

    def losses(self, name: str) -> int:
        return self.status(name).losses

    def restarts(self, name: str) -> int:
        """How often `name` came back after a death (ended deaths)."""
        return self.status(name).deaths

    def deaths(self, name: str) -> int:
        """How often `name` was dead (lost for grace_s or more), the current loss included."""
        return self.status(name).deaths + (self.dead_for(name) is not None)

    def dead_for(self, name: str) -> float | None:
        """Seconds `name` has been lost beyond the grace, or None when it is
        alive, within the grace, or never seen (not monitored)."""
        s = self.status(name)
        if not s.seen or s.alive:
            return None
        lost = self.clock() - s.since
        return lost if lost >= self.grace_s else None

    def died_message(self, name: str, phase: str, what: str = '') -> str | None:
        """'<name> node died during <phase>: ...' when `name` is dead, else None."""
        lost = self.dead_for(name)
        if lost is None:
            return None
        tail = f' ({what})' if what else ''
        return (f'{name} node died during {phase}: no liveliness on {self.topic(name)} for '
                f'{lost + LEASE_S:.1f} s{tail}')

    def wait_alive(self, name: str, timeout_s: float) -> bool:
        """Block until `name` is alive (True) or timeout_s passed (False).
        A never-seen dependency counts as alive (it is not monitored)."""
        end = self.clock() + timeout_s
        with self._lock:
            while True:
                s = self._st.setdefault(name, DependencyStatus(name))
                if s.alive or not s.seen:
                    return True
                left = end - self.clock()
                if left <= 0:
                    return False
                self._lock.wait(min(left, 0.2))
