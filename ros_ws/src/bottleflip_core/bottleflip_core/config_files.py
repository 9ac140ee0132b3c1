"""Finding a package's YAML config and merging a user's partial file over it:
the one way every package (scenario, planner settings, detector parameters)
does it. ROS-free; the ament index is only consulted when it is installed."""
from __future__ import annotations

import copy
import os
from collections.abc import Mapping


def packaged_config_path(package: str, module_file: str, filename: str) -> str | None:
    """Absolute path of `filename` in the package's config/ folder: beside the
    source tree of the module `module_file` (pass `__file__`), else in the
    install space's share/<package>/config; None when neither exists."""
    here = os.path.dirname(os.path.abspath(module_file))
    candidates = [os.path.join(here, '..', 'config', filename)]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory(package), 'config', filename))
    except Exception:  # noqa: BLE001 - ament index absent outside a ROS environment
        pass
    for c in candidates:
        if os.path.isfile(c):
            return os.path.realpath(c)
    return None


def merge_mappings(base: Mapping, over: Mapping) -> dict:
    """A deep copy of `base` with `over` merged in: nested mappings merge key
    by key, every other value of `over` replaces the one in `base`."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge_mappings(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out
