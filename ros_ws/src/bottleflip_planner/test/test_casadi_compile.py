"""casadi_compile: a compiled CasADi function computes what the SX function
computes, is cached on disk and reloaded, and falls back to the SX function
(with the reason) when compiling is off or impossible."""
import os

import casadi as ca
import numpy as np
import pytest

from bottleflip_planner import casadi_compile as CC


def _fn(name='bf_test_fn', k=3.0):
    x = ca.SX.sym('x', 4)
    b = ca.SX.sym('b', 2)
    return ca.Function(name, [x, b], [ca.sin(x) * b[0] + k * ca.norm_2(x) + b[1], ca.mmin(x)])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv('BOTTLEFLIP_CACHE_DIR', str(tmp_path))
    monkeypatch.setattr(CC, '_LOADED', {})
    return tmp_path


@pytest.mark.skipif(CC.compiler() is None, reason='no C compiler on this machine')
def test_compiled_function_equals_the_sx_function_and_is_cached(cache):
    f = _fn()
    before = CC.status()
    g = CC.compiled(f)
    assert g is not f and g.class_name() == 'External'
    assert CC.status()['compiled'] == before['compiled'] + 1
    files = os.listdir(cache / 'casadi_c')
    assert len(files) == 1 and files[0].startswith('bf_test_fn-') and files[0].endswith('.so')
    rng = np.random.default_rng(0)
    X, B = rng.normal(size=(4, 50)), np.array([0.7, -0.2])
    for a, b in zip(f.map(50)(X, B), g.map(50)(X, B)):
        assert np.array_equal(np.asarray(a), np.asarray(b))     # the same operations: bit-identical
    # a new process (empty in-memory table) loads the file instead of compiling
    CC._LOADED.clear()
    s = CC.status()
    h = CC.compiled(_fn())
    assert CC.status()['loaded_from_cache'] == s['loaded_from_cache'] + 1
    assert CC.status()['compiled'] == s['compiled']
    assert np.array_equal(np.asarray(h(X[:, 0], B)[0]), np.asarray(f(X[:, 0], B)[0]))
    # another function under the same name gets its own file
    CC.compiled(_fn(k=4.0))
    assert len(os.listdir(cache / 'casadi_c')) == 2


def test_off_switch_and_missing_compiler_fall_back_to_the_sx_function(cache, monkeypatch):
    f = _fn('bf_test_off')
    monkeypatch.setenv('BOTTLEFLIP_CASADI_COMPILE', '0')
    assert CC.compiled(f) is f
    assert 'off' in CC.status()['reason']
    monkeypatch.setenv('BOTTLEFLIP_CASADI_COMPILE', '1')
    monkeypatch.setenv('CC', '')
    monkeypatch.setenv('PATH', str(cache))          # no cc / gcc / clang here
    assert CC.compiler() is None
    assert CC.compiled(f) is f
    assert 'no C compiler' in CC.status()['reason']
    assert not (cache / 'casadi_c').exists()


@pytest.mark.skipif(CC.compiler() is None, reason='no C compiler on this machine')
def test_a_failing_compiler_falls_back_with_its_message(cache, monkeypatch):
    fake = cache / 'cc'
    fake.write_text('#!/bin/sh\necho "cc: broken on purpose" >&2\nexit 3\n')
    fake.chmod(0o755)
    monkeypatch.setenv('CC', str(fake))
    f = _fn('bf_test_broken')
    assert CC.compiled(f) is f
    assert 'exit 3' in CC.status()['reason'] and 'broken on purpose' in CC.status()['reason']
    assert [p for p in os.listdir(cache / 'casadi_c') if p.endswith('.so')] == []
