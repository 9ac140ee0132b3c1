"""CasADi functions compiled to machine code with the system C compiler,
cached on disk (issue 15: the dense limit check of every returned plan).

`compiled(f)` generates C for the CasADi Function `f` (CasADi's code
generator), compiles it once with `cc -O2 -shared -fPIC` into
$BOTTLEFLIP_CACHE_DIR/casadi_c/<name>-<digest>.so (default
~/.cache/bottleflip/casadi_c; the digest is the SHA-256 of the generated C and
the compiler command, so a changed function gets a new file) and returns the
loaded external Function, which computes the same numbers as `f` (the same
operations in the same order; no fast-math). A later process loads the file
in milliseconds. Concurrent processes may compile the same file: each writes
its own temporary file and renames it into place (atomic on one file system).

When no C compiler is found, the compile fails or BOTTLEFLIP_CASADI_COMPILE is
0 / false / off, it returns `f` itself (CasADi's SX virtual machine: the same
numbers, 5-10x slower) and says why once in the log (`logging`, logger
`bottleflip_planner.casadi_compile`); `status()` reports what happened.

Measured on a 758-sample swing (bench/bench_dense_check.py): torques and grasp
utilisation 20 ms -> 3 ms; the clearance of 238 sphere pairs 31 ms -> 5 ms
(the minimum over the pairs is taken in the compiled code: converting the
238 x 758 result to numpy alone took 16 ms).

No ROS import.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import threading

import casadi as ca

from bottleflip_planner.envelope import cache_subdir

LOG = logging.getLogger(__name__)
CFLAGS = ('-O2', '-shared', '-fPIC')
_LOADED: dict = {}
_LOCK = threading.Lock()
_STATUS = {'compiled': 0, 'loaded_from_cache': 0, 'fallback': 0, 'reason': ''}


def enabled() -> bool:
    return os.environ.get('BOTTLEFLIP_CASADI_COMPILE', '1').strip().lower() not in ('0', 'false', 'off', 'no')


def compiler() -> str | None:
    """The C compiler's path ($CC, else cc / gcc / clang on PATH), or None."""
    for c in (os.environ.get('CC'), 'cc', 'gcc', 'clang'):
        if c and shutil.which(c):
            return shutil.which(c)
    return None


def cache_dir() -> str:
    return cache_subdir('casadi_c')


def status() -> dict:
    """Counts of compiled / cache-loaded / fallback functions in this process and the
    last fallback's reason."""
    return dict(_STATUS)


def _fallback(f: ca.Function, reason: str) -> ca.Function:
    _STATUS['fallback'] += 1
    if _STATUS['reason'] != reason:
        LOG.warning('CasADi function %s not compiled (%s): using the SX virtual machine (same numbers, slower)',
                    f.name(), reason)
    _STATUS['reason'] = reason
    return f


def generate_c(f: ca.Function) -> str:
    """The C source CasADi generates for f (no header, no main)."""
    with tempfile.TemporaryDirectory(prefix='bf_cg_') as d:
        name = f'{f.name()}.c'
        cg = ca.CodeGenerator(name, {'with_header': False})
        cg.add(f)
        cg.generate(d + os.sep)
        with open(os.path.join(d, name)) as fh:
            return fh.read()


def compiled(f: ca.Function) -> ca.Function:
    """f as compiled machine code (an external Function with f's inputs and outputs),
    or f itself when compiling is off or impossible (module docstring)."""
    if not enabled():
        return _fallback(f, 'BOTTLEFLIP_CASADI_COMPILE is off')
    cc = compiler()
    if cc is None:
        return _fallback(f, 'no C compiler (cc, gcc, clang) on PATH')
    try:
        src = generate_c(f)
    except Exception as e:  # noqa: BLE001  (CasADi raises RuntimeError subclasses)
        return _fallback(f, f'code generation failed: {e}')
    digest = hashlib.sha256('\0'.join((src, os.path.basename(cc)) + CFLAGS).encode()).hexdigest()[:20]
    key = (f.name(), digest)
    with _LOCK:
        if key in _LOADED:
            return _LOADED[key]
        out_dir = cache_dir()
        so = os.path.join(out_dir, f'{f.name()}-{digest}.so')
        try:
            if os.path.exists(so):
                ext = ca.external(f.name(), so)
                _STATUS['loaded_from_cache'] += 1
            else:
                os.makedirs(out_dir, exist_ok=True)
                with tempfile.TemporaryDirectory(prefix='bf_cc_', dir=out_dir) as d:
                    c_path = os.path.join(d, f'{f.name()}.c')
                    with open(c_path, 'w') as fh:
                        fh.write(src)
                    tmp_so = os.path.join(d, f'{f.name()}.so')
                    r = subprocess.run([cc, *CFLAGS, c_path, '-o', tmp_so, '-lm'], capture_output=True, text=True,
                                       timeout=600)
                    if r.returncode != 0:
                        return _fallback(f, f'{os.path.basename(cc)} exit {r.returncode}: {r.stderr.strip()[:300]}')
                    os.replace(tmp_so, so)
                ext = ca.external(f.name(), so)
                _STATUS['compiled'] += 1
                LOG.info('compiled CasADi function %s into %s', f.name(), so)
        except (OSError, RuntimeError, subprocess.SubprocessError) as e:
            return _fallback(f, f'{type(e).__name__}: {e}')
        _LOADED[key] = ext
        return ext
