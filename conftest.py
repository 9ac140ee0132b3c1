"""Root pytest configuration: the benchmark tools (bench/tools: PyBullet
free-flight scenes, the paper's baseline formulations) are importable by the
tests that check the planner against them."""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), 'bench', 'tools'))
