"""A node whose start-up fails on bad input says so in one line and exits
with code 2, without a traceback: a parameter of the wrong type on the
command line (`--ros-args -p max_plan_time_s:=5` for a double), a value
rclpy refuses, a scenario file that is missing or wrong, a settings file the
node's own checks refuse (the caller names those exception types). Anything
else is a bug and keeps its traceback. A ROS adapter (imports rclpy).
"""
from __future__ import annotations

import re
import sys

from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterAlreadyDeclaredException)

from bottleflip_core.scenario import ScenarioError

EXIT_BAD_INPUT = 2
_PARAMETER_ERRORS = (InvalidParameterTypeException, InvalidParameterValueException,
                     ParameterAlreadyDeclaredException)


def bad_input_message(exc: BaseException, bad_input: tuple = ()) -> str | None:
    """The one-line message for a start-up failure on bad input, or None when
    `exc` is not one (then it is a bug: let it raise). bad_input: the node's
    own exception types that mean a bad parameter or file."""
    if isinstance(exc, InvalidParameterTypeException):
        text = str(exc).split(': ')[0]
        m = re.search(r"to '(-?\d+)' of type 'INTEGER', expecting type 'DOUBLE'", text)
        if m:
            text += f' (a double parameter needs a decimal point: write {m.group(1)}.0, not {m.group(1)})'
        return f'bad parameter: {text}'
    if isinstance(exc, _PARAMETER_ERRORS):
        return f'bad parameter: {exc}'
    if isinstance(exc, (ScenarioError,) + tuple(bad_input)):
        return str(exc)
    return None


def exit_code_for(node_name: str, exc: BaseException, bad_input: tuple = ()) -> int:
    """For a main's `except Exception`: write `node_name: message` to stderr and
    return EXIT_BAD_INPUT for bad input; re-raise anything else."""
    msg = bad_input_message(exc, bad_input)
    if msg is None:
        raise exc
    sys.stderr.write(f'{node_name}: {msg}\n')
    sys.stderr.flush()
    return EXIT_BAD_INPUT
