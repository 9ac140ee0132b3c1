"""The package layout as a test: an AST scan of every module under ros_ws/src
(no new dependency) that fails on an import circle between modules, or on a
package importing one it must not (docs/ARCHITECTURE.md, "Packages").

Allowed, per package (besides the standard library and third-party modules):
- bottleflip_core: nothing of ours but bottleflip_interfaces (messages, in
  msg_conversions only; every other core module is ROS-free);
- sim, perception, planner, viz: only bottleflip_core and bottleflip_interfaces;
- executive: all of them.
Besides: no module outside a package's node file imports rclpy, and inside
bottleflip_planner no module uses another module's private (_name) names.
"""
from __future__ import annotations

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(ROOT, 'ros_ws', 'src')

ALLOWED = {
    'bottleflip_core': {'bottleflip_interfaces'},
    'bottleflip_sim': {'bottleflip_core', 'bottleflip_interfaces'},
    'bottleflip_perception': {'bottleflip_core', 'bottleflip_interfaces'},
    'bottleflip_planner': {'bottleflip_core', 'bottleflip_interfaces'},
    'bottleflip_viz': {'bottleflip_core', 'bottleflip_interfaces'},
    'bottleflip_executive': {'bottleflip_core', 'bottleflip_interfaces', 'bottleflip_sim',
                             'bottleflip_perception', 'bottleflip_planner', 'bottleflip_viz'},
}
# The ROS adapters: the only modules that may import rclpy or message packages.
ROS_MODULES = {'bottleflip_core.msg_conversions', 'bottleflip_core.ros_executor', 'bottleflip_core.node_startup',
               'bottleflip_sim.sim_publishers'}
ROS_PREFIXES = ('rclpy', 'rcl_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'trajectory_msgs',
                'builtin_interfaces', 'rosgraph_msgs', 'visualization_msgs', 'std_srvs', 'bottleflip_interfaces')


def scan(src: str):
    """({dotted module name: path}, {module: [(imported name, line, names)]})
    of every Python module of our packages under `src`."""
    modules = {}
    for pkg in ALLOWED:
        base = os.path.join(src, pkg)
        for dirpath, _, files in os.walk(os.path.join(base, pkg)):
            for f in files:
                if f.endswith('.py'):
                    rel = os.path.relpath(os.path.join(dirpath, f), base)[:-3].split(os.sep)
                    if rel[-1] == '__init__':
                        rel = rel[:-1]
                    modules['.'.join(rel)] = os.path.join(dirpath, f)
    graph = {m: _imports(m, p, p.endswith('__init__.py')) for m, p in modules.items()}
    return modules, graph


def _imports(mod: str, path: str, is_pkg: bool):
    """[(imported dotted name, line, names imported)] of one module (absolute
    and relative imports, also those inside functions)."""
    tree = ast.parse(open(path).read(), path)
    here = mod.split('.') if is_pkg else mod.split('.')[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno, ()) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.append((name, node.lineno, tuple(a.name for a in node.names)))
    return out


def forbidden_imports(modules, graph):
    bad = []
    for mod, imps in graph.items():
        pkg = mod.split('.')[0]
        for name, line, _ in imps:
            top = name.split('.')[0]
            if top.startswith('bottleflip_') and top != pkg and top not in ALLOWED[pkg]:
                bad.append(f'{modules[mod]}:{line}: {pkg} imports {name}')
    return bad


def ros_imports_outside_adapters(modules, graph):
    bad = []
    for mod, imps in graph.items():
        if mod.endswith('_node') or mod in ROS_MODULES:
            continue
        for name, line, _ in imps:
            if name.split('.')[0] in ROS_PREFIXES:
                bad.append(f'{modules[mod]}:{line}: {mod} imports {name}')
    return bad


def import_circles(modules, graph):
    """Strongly connected components (> 1 module) of the module import graph.
    A package's __init__ re-exporting its own submodules is not a circle."""
    edges = {m: set() for m in modules}
    for mod, imps in graph.items():
        for name, _, names in imps:
            hits = ([name] if name in modules else []) + [f'{name}.{n}' for n in names
                                                          if f'{name}.{n}' in modules]
            for tgt in hits:
                if tgt != mod and not mod.startswith(tgt + '.') and not tgt.startswith(mod + '.'):
                    edges[mod].add(tgt)
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))
    for v in edges:
        if v not in index:
            strong(v)
    return comps


def private_names_across_modules(modules, graph):
    bad = []
    for mod, imps in graph.items():
        for name, line, names in imps:
            if name.split('.')[0].startswith('bottleflip_'):
                bad += [f'{modules[mod]}:{line}: from {name} import {n}' for n in names
                        if n.startswith('_') and not n.startswith('__')]
        tree = ast.parse(open(modules[mod]).read())
        aliases = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                aliases |= {(a.asname or a.name) for a in node.names if a.name in modules}
            elif isinstance(node, ast.ImportFrom) and node.module:
                aliases |= {(a.asname or a.name) for a in node.names if f'{node.module}.{a.name}' in modules}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith('_') and not node.attr.startswith('__')):
                bad.append(f'{modules[mod]}:{node.lineno}: {node.value.id}.{node.attr}')
    return bad


MODULES, GRAPH = scan(SRC)


def test_scan_found_every_package():
    for pkg in ALLOWED:
        assert pkg in MODULES, f'{pkg} not found under {SRC}'
    assert len(MODULES) > 40


def test_no_package_imports_one_it_must_not():
    bad = forbidden_imports(MODULES, GRAPH)
    assert not bad, 'forbidden imports:\n' + '\n'.join(bad)


def test_only_node_files_and_msg_conversions_import_ros():
    bad = ros_imports_outside_adapters(MODULES, GRAPH)
    assert not bad, 'ROS imports outside the adapters:\n' + '\n'.join(bad)


def test_no_import_circle():
    comps = import_circles(MODULES, GRAPH)
    assert not comps, 'import circles:\n' + '\n'.join(' <-> '.join(c) for c in comps)


def test_no_private_name_used_across_modules():
    bad = private_names_across_modules(MODULES, GRAPH)
    assert not bad, 'private names used across modules:\n' + '\n'.join(bad)


def test_checker_reports_what_it_must(tmp_path):
    """The checks can fail: a synthetic tree with a forbidden import, a
    circle, a private name and an rclpy import in a library is reported."""
    def write(rel, text):
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for pkg in ALLOWED:
        write(f'{pkg}/{pkg}/__init__.py', '')
    write('bottleflip_sim/bottleflip_sim/world.py', 'from bottleflip_planner import swing\n')
    write('bottleflip_planner/bottleflip_planner/swing.py', 'from . import release\nimport rclpy\n')
    write('bottleflip_planner/bottleflip_planner/release.py',
          'from bottleflip_planner import swing as S\nx = S._private\n')
    mods, graph = scan(str(tmp_path))
    assert any('bottleflip_sim imports bottleflip_planner' in b for b in forbidden_imports(mods, graph))
    assert ['bottleflip_planner.release', 'bottleflip_planner.swing'] in import_circles(mods, graph)
    assert any('S._private' in b for b in private_names_across_modules(mods, graph))
    assert any('imports rclpy' in b for b in ros_imports_outside_adapters(mods, graph))
