"""keyboard_interrupt_on_sigint: a process started with SIGINT ignored (a
shell's background job) gets KeyboardInterrupt on Ctrl-C after the call, and
keeps ignoring it without."""
import os
import signal
import subprocess
import sys
import time

import pytest

CORE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHILD = """
import sys, time
sys.path.insert(0, {core!r})
from bottleflip_core.signals import keyboard_interrupt_on_sigint
if {call}:
    keyboard_interrupt_on_sigint()
try:
    print('ready', flush=True)   # inside the try: a SIGINT right after it is caught too
    time.sleep(30)
except KeyboardInterrupt:
    print('interrupted', flush=True)
    sys.exit(3)
"""


def _ignoring_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize('call', [True, False])
def test_sigint_is_a_keyboard_interrupt_also_when_started_ignored(call):
    p = subprocess.Popen([sys.executable, '-c', CHILD.format(core=CORE, call=call)], stdout=subprocess.PIPE,
                         text=True, preexec_fn=_ignoring_sigint)
    try:
        assert p.stdout.readline().strip() == 'ready'
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        if call:
            assert p.wait(timeout=10) == 3
            assert p.stdout.read().strip() == 'interrupted'
            assert time.monotonic() - t0 < 5.0
        else:
            with pytest.raises(subprocess.TimeoutExpired):
                p.wait(timeout=1.0)     # still ignored: the call is what changes it
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
