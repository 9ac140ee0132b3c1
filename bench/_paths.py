"""Puts the workspace packages (source tree) and bench/tools on sys.path, so the
benchmarks run from a checkout without a colcon build: `import _paths`."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('bottleflip_core', 'bottleflip_sim', 'bottleflip_perception', 'bottleflip_planner',
            'bottleflip_executive')
for _p in (os.path.join(ROOT, 'bench', 'tools'),) + tuple(
        os.path.join(ROOT, 'ros_ws', 'src', p) for p in PACKAGES):
    if _p not in sys.path:
        sys.path.insert(0, _p)
