"""Who owns the simulated scene: one throw at a time, without ROS.

A throw claims the scene with its first call, its reset (a non-empty
`owner`, the executive's node name). While the scene is owned, a reset or a trajectory of any other
caller is refused with a message naming the owner. The owner gives the scene
back itself (`release`), or it lapses `lease_s` wall seconds after the owner's
last call ended (a dead executive does not lock the scene for ever; a
restarted one, with the same name, takes its scene back at once). An
explicit abort (a reset with `abort`) takes the scene from its owner: the
owner's running trajectory is stopped and its next call refused, both with
"aborted by /sim/reset ..." naming who reset. Anonymous callers (owner "")
never own the scene and, when it is free, are served as before.

`SceneOwnership` only decides and words the answers; the simulator's server
(sim_server.SimServer) asks it before each job and stops the running job.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

DEFAULT_LEASE_S = 120.0


class SceneBusy(RuntimeError):
    """A call refused because another caller owns the scene; str(e) says who."""


class JobAborted(RuntimeError):
    """The running job was stopped (an abort reset); str(e) says by whom."""


def describe(caller: str) -> str:
    """A caller for messages: its name, or 'an anonymous caller'."""
    return repr(caller) if caller else 'an anonymous caller'


class SceneOwnership:
    """The scene's owner and its lease (thread-safe). clock: wall seconds."""

    def __init__(self, lease_s: float = DEFAULT_LEASE_S, clock: Callable[[], float] = time.monotonic):
        if not lease_s > 0:
            raise ValueError(f'scene_lease_s: must be > 0, got {lease_s}')
        self.lease_s = float(lease_s)
        self.clock = clock
        self._lock = threading.Lock()
        self.owner = ''              # '' = free
        self._since = 0.0            # when the owner claimed the scene
        self._last = 0.0             # end of the owner's last call
        self._busy = 0               # owner's calls in progress
        self._taken = {}             # former owner -> why it lost the scene (told on its next call)

    def _expired(self, now: float) -> bool:
        return bool(self.owner) and self._busy == 0 and now - self._last > self.lease_s

    def _owned_by_other(self, caller: str, now: float) -> bool:
        if self.owner and self._expired(now):
            self.owner = ''
        return bool(self.owner) and self.owner != caller

    def busy_message(self, what: str) -> str:
        """Why `what` is refused while the scene is owned."""
        now = self.clock()
        return (f'{what} refused: the scene belongs to {describe(self.owner)} (a throw, claimed '
                f'{now - self._since:.1f} s ago); wait until it ends, or reset with abort: true to stop it')

    def begin(self, caller: str, what: str, new_throw: bool = False, abort: bool = False) -> str | None:
        """Before a call of `caller` (`what`: e.g. '/sim/reset'). A caller
        with a name takes the free scene (or keeps its own). Raises SceneBusy
        when another caller owns the scene (unless abort), or JobAborted when
        `caller` lost the scene to an abort since its last call (told once;
        new_throw: the call starts a new throw, its reset, so it is not told).
        Returns the former owner when abort took the scene from it (its running
        job must then be stopped), else None. Pair with end()."""
        now = self.clock()
        with self._lock:
            if caller and caller in self._taken and not new_throw:
                raise JobAborted(self._taken.pop(caller))
            self._taken.pop(caller, None)
            taken_from = None
            if self._owned_by_other(caller, now):
                if not abort:
                    raise SceneBusy(self.busy_message(what))
                taken_from = self.owner
                self._taken[taken_from] = (f'aborted by {what} (abort: true) from {describe(caller)} '
                                           f'{now - self._since:.1f} s into the throw')
                self.owner, self._busy = '', 0
            if caller:
                if self.owner != caller:
                    self.owner, self._since, self._busy = caller, now, 0
                self._busy += 1
            return taken_from

    def end(self, caller: str) -> None:
        """After a call begun with begin(caller)."""
        with self._lock:
            if caller and caller == self.owner:
                self._busy = max(0, self._busy - 1)
                self._last = self.clock()

    def release(self, caller: str) -> str:
        """The owner gives the scene back; returns a one-line answer. Raises
        SceneBusy when another caller owns it."""
        with self._lock:
            self._taken.pop(caller, None)
            if not self.owner or self._expired(self.clock()):
                self.owner = ''
                return 'scene was not owned'
            if self.owner != caller:
                raise SceneBusy(self.busy_message('release'))
            self.owner, self._busy = '', 0
            return 'scene released'

    def abort_reason(self, former_owner: str) -> str:
        """The message a stopped job of former_owner answers with."""
        with self._lock:
            return self._taken.get(former_owner, 'aborted')


__all__ = ['SceneOwnership', 'SceneBusy', 'JobAborted', 'describe', 'DEFAULT_LEASE_S']
