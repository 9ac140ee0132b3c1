"""A subset of the `ros2` command for installs without ros2cli (ROS 2 from wheels).

Same syntax and YAML output as the real command for:
  ros2 topic list|echo|hz|pub|info     ros2 service list|type|call
  ros2 node list                       ros2 interface show|list
  ros2 param list|get|set|describe     ros2 run <package> <executable> [args]
Where a real ros2cli is installed, scripts/env.sh leaves that one on PATH.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time

import yaml

EXIT_USAGE = 2


class CliError(Exception):
    """A user error: printed without a traceback, exit code 1."""


# --------------------------------------------------------------------------
# interface types
# --------------------------------------------------------------------------
def split_type(name: str, default_kind: str):
    """'pkg/msg/Name' or 'pkg/Name' -> (pkg, kind, Name)."""
    parts = name.strip().split('/')
    if len(parts) == 2:
        parts = [parts[0], default_kind, parts[1]]
    if len(parts) != 3 or not all(parts):
        raise CliError(f"The passed type '{name}' is invalid: expected '<package>/{default_kind}/<Name>'")
    return parts


def import_type(name: str, default_kind: str = 'msg'):
    """Import the Python class of an interface type name; clear error if unknown."""
    pkg, kind, typ = split_type(name, default_kind)
    if kind not in ('msg', 'srv', 'action'):
        raise CliError(f"The passed type '{name}' is invalid: kind must be msg, srv or action")
    try:
        mod = importlib.import_module(f'{pkg}.{kind}')
    except ImportError:
        raise CliError(f"The passed type '{name}' is invalid: package '{pkg}' has no {kind} "
                       f'interfaces (is it built and the workspace sourced?)') from None
    try:
        return getattr(mod, typ)
    except AttributeError:
        raise CliError(f"The passed type '{name}' is invalid: '{pkg}/{kind}' has no '{typ}'") from None


def type_name_of(cls) -> str:
    mod = cls.__module__.split('.')
    return f'{mod[0]}/{mod[1]}/{cls.__name__}'


# --------------------------------------------------------------------------
# message <-> plain data (YAML)
# --------------------------------------------------------------------------
def msg_to_data(msg):
    """Message -> nested dict/list of plain values, field order kept."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {f: msg_to_data(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ('ndarray', 'array'):
        return [msg_to_data(v) for v in msg]
    if hasattr(msg, 'item') and not isinstance(msg, (str, bytes)):  # numpy scalar
        return msg.item()
    return msg


class _Dumper(yaml.SafeDumper):
    pass


def _float_repr(dumper, value):
    if math.isnan(value):
        text = '.nan'
    elif math.isinf(value):
        text = '.inf' if value > 0 else '-.inf'
    else:
        text = repr(float(value))
    return dumper.represent_scalar('tag:yaml.org,2002:float', text)


_Dumper.add_representer(float, _float_repr)


def to_yaml(data) -> str:
    return yaml.dump(data, Dumper=_Dumper, default_flow_style=False, sort_keys=False,
                     allow_unicode=True, width=float('inf'))


def set_fields(msg, values, path=''):
    """Fill `msg` from a dict (parsed YAML). Raises CliError naming the field."""
    if values is None:
        return msg
    if not isinstance(values, dict):
        raise CliError(f"Failed to populate field '{path or '<root>'}': expected a mapping, got {values!r}")
    fields = msg.get_fields_and_field_types()
    for key, val in values.items():
        where = f'{path}.{key}' if path else str(key)
        if key not in fields:
            raise CliError(f"Failed to populate field: '{type(msg).__name__}' has no field '{where}' "
                           f"(fields: {', '.join(fields)})")
        cur = getattr(msg, key)
        try:
            if hasattr(cur, 'get_fields_and_field_types'):
                set_fields(cur, val, where)
                continue
            ftype = fields[key]
            if ftype.startswith('sequence<') or ftype.endswith(']'):
                if not isinstance(val, list):
                    raise CliError(f"Failed to populate field '{where}': expected a list, got {val!r}")
                elem_cls = _sequence_element_class(msg, key)
                if elem_cls is not None:
                    items = []
                    for i, v in enumerate(val):
                        items.append(set_fields(elem_cls(), v, f'{where}[{i}]'))
                    setattr(msg, key, items)
                else:
                    setattr(msg, key, [_coerce(ftype, v, where) for v in val])
            else:
                setattr(msg, key, _coerce(ftype, val, where))
        except CliError:
            raise
        except (AssertionError, TypeError, ValueError) as e:
            raise CliError(f"Failed to populate field '{where}' ({fields[key]}) with {val!r}: {e}") from None
    return msg


def _sequence_element_class(msg, key):
    idx = list(msg.get_fields_and_field_types()).index(key)
    slot = msg.SLOT_TYPES[idx]
    vt = getattr(slot, 'value_type', None)
    if vt is not None and hasattr(vt, 'namespaces'):  # NamespacedType
        mod = importlib.import_module('.'.join(vt.namespaces))
        return getattr(mod, vt.name)
    return None


def _coerce(ftype, val, where):
    base = ftype.split('<')[-1].rstrip('>').split('[')[0]
    if base in ('double', 'float'):
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise CliError(f"Failed to populate field '{where}' ({ftype}): {val!r} is not a number")
        return float(val)
    if base.startswith(('int', 'uint')) or base in ('octet', 'char', 'byte'):
        if isinstance(val, bool) or not isinstance(val, int):
            raise CliError(f"Failed to populate field '{where}' ({ftype}): {val!r} is not an integer")
        bits = {'octet': 8, 'char': 8, 'byte': 8}.get(base) or int(base.lstrip('uint') or 32)
        lo, hi = (0, 2 ** bits - 1) if base.startswith('uint') or base in ('octet', 'byte') \
            else (-2 ** (bits - 1), 2 ** (bits - 1) - 1)
        if not lo <= val <= hi:   # the message would wrap it silently
            raise CliError(f"Failed to populate field '{where}' ({ftype}): {val} outside [{lo}, {hi}]")
        return val
    if base == 'boolean':
        if not isinstance(val, bool):
            raise CliError(f"Failed to populate field '{where}' (boolean): {val!r} is not true/false")
        return val
    if base.startswith(('string', 'wstring')):
        return str(val)
    return val


def parse_yaml_values(text: str):
    if text is None or text.strip() == '':
        return {}
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise CliError(f'The passed value is not valid YAML: {e}') from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise CliError(f"The passed value needs to be a dictionary in YAML format, got: {text!r}")
    return values


# --------------------------------------------------------------------------
# node helpers
# --------------------------------------------------------------------------
class Session:
    def __init__(self):
        import rclpy
        self.rclpy = rclpy
        rclpy.init(args=None)
        self.node = rclpy.create_node(f'_ros2cli_lite_{os.getpid()}', start_parameter_services=False)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def discover(self, max_seconds):
        """Spin until the graph is discovered: at least 2.5 s, another node seen
        and the graph unchanged for 2 s, or max_seconds (there is no ros2
        daemon here; SHM discovery of several participants takes seconds, and
        a loaded machine delivers a node's endpoints well after the node)."""
        start = time.monotonic()
        end = start + max(max_seconds, 3.0)
        last, stable_since = None, time.monotonic()
        while time.monotonic() < end:
            self.spin_for(0.1)
            nodes = [n for n, _ in self.node.get_node_names_and_namespaces() if not _own(n)]
            snap = (tuple(sorted(nodes)), tuple(sorted(n for n, _ in self.node.get_topic_names_and_types())),
                    tuple(sorted(n for n, _ in self.node.get_service_names_and_types())))
            if snap != last:
                last, stable_since = snap, time.monotonic()
            elif nodes and time.monotonic() - stable_since > 2.0 and time.monotonic() - start > 2.5:
                return

    def close(self):
        try:
            self.node.destroy_node()
            self.rclpy.try_shutdown()
        except Exception:  # noqa: BLE001 - best effort on exit
            pass

    def wait_for_topic(self, topic, timeout):
        end = time.monotonic() + timeout
        while True:
            for name, types in self.node.get_topic_names_and_types():
                if name == topic and types:
                    return types[0]
            if time.monotonic() > end:
                return None
            self.spin_for(0.1)


def _own(name):
    return '_ros2cli_lite_' in name


def _qos_for(session, topic):
    """QoS compatible with the topic's publishers (like ros2's adaptive echo)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    # The topic's type may be known from its subscribers before any publisher
    # is discovered: wait briefly for one, and without one subscribe best
    # effort, which receives from reliable and best-effort publishers alike.
    infos = session.node.get_publishers_info_by_topic(topic)
    end = time.monotonic() + 3.0
    while not infos and time.monotonic() < end:
        session.spin_for(0.1)
        infos = session.node.get_publishers_info_by_topic(topic)
    rel = ReliabilityPolicy.BEST_EFFORT
    dur = DurabilityPolicy.VOLATILE
    if infos and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
        rel = ReliabilityPolicy.RELIABLE
    if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        dur = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(depth=10, reliability=rel, durability=dur)


def _resolve(name):
    return name if name.startswith('/') else '/' + name


# --------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------
def cmd_topic_list(a):
    s = Session()
    try:
        s.discover(a.spin_time)
        for name, types in sorted(s.node.get_topic_names_and_types()):
            if a.show_types:
                print(f"{name} [{', '.join(types)}]")
            else:
                print(name)
    finally:
        s.close()
    return 0


def cmd_topic_info(a):
    s = Session()
    try:
        topic = _resolve(a.topic)
        typ = s.wait_for_topic(topic, a.spin_time + 2)
        if typ is None:
            raise CliError(f"Unknown topic '{topic}'")
        pubs = [p for p in s.node.get_publishers_info_by_topic(topic) if not _own(p.node_name)]
        subs = [p for p in s.node.get_subscriptions_info_by_topic(topic) if not _own(p.node_name)]
        print(f'Type: {typ}')
        print(f'Publisher count: {len(pubs)}')
        if a.verbose:
            for p in pubs:
                print(f'\nNode name: {p.node_name}\nNode namespace: {p.node_namespace}\n'
                      f'Endpoint type: PUBLISHER\nQoS profile:\n  Reliability: {p.qos_profile.reliability.name}\n'
                      f'  Durability: {p.qos_profile.durability.name}')
        print(f'Subscription count: {len(subs)}')
        if a.verbose:
            for p in subs:
                print(f'\nNode name: {p.node_name}\nNode namespace: {p.node_namespace}\n'
                      f'Endpoint type: SUBSCRIPTION\nQoS profile:\n  Reliability: {p.qos_profile.reliability.name}')
    finally:
        s.close()
    return 0


def _field_get(data, field):
    for part in field.split('.'):
        if not isinstance(data, dict) or part not in data:
            raise CliError(f"Invalid field '{field}': '{part}' not found")
        data = data[part]
    return data


def cmd_topic_echo(a):
    s = Session()
    try:
        topic = _resolve(a.topic)
        if a.type:
            cls = import_type(a.type)
        else:
            typ = s.wait_for_topic(topic, a.timeout)
            if typ is None:
                raise CliError(f"Could not determine the type for the passed topic '{topic}' "
                               f'(no publisher within {a.timeout} s)')
            cls = import_type(typ)
        if not a.type:
            s.spin_for(0.2)
        qos = _qos_for(s, topic)
        state = {'n': 0}

        def cb(msg):
            data = msg_to_data(msg)
            if a.field:
                data = _field_get(data, a.field)
            if a.no_arr:
                data = _strip_arrays(data)
            out = to_yaml(data) if isinstance(data, (dict, list)) else f'{data}\n'
            sys.stdout.write(out + '---\n')
            sys.stdout.flush()
            state['n'] += 1

        s.node.create_subscription(cls, topic, cb, qos)
        limit = 1 if a.once else a.times
        end = time.monotonic() + a.timeout if a.timeout_after_first is None else None
        while s.rclpy.ok():
            s.rclpy.spin_once(s.node, timeout_sec=0.1)
            if limit and state['n'] >= limit:
                break
            if a.once and end is not None and state['n'] == 0 and time.monotonic() > end:
                raise CliError(f"No message on '{topic}' within {a.timeout} s")
    except KeyboardInterrupt:
        pass
    finally:
        s.close()
    return 0


def _strip_arrays(data):
    if isinstance(data, dict):
        return {k: (f'<array type: length {len(v)}>' if isinstance(v, list) and v and
                    not isinstance(v[0], dict) else _strip_arrays(v)) for k, v in data.items()}
    return data


def cmd_topic_hz(a):
    s = Session()
    try:
        topic = _resolve(a.topic)
        typ = s.wait_for_topic(topic, 10.0)
        if typ is None:
            raise CliError(f"Unknown topic '{topic}'")
        cls = import_type(typ)
        stamps = []

        def cb(_msg):
            stamps.append(time.monotonic())
            del stamps[:-a.window]

        s.node.create_subscription(cls, topic, cb, _qos_for(s, topic))
        last_print = time.monotonic()
        end = time.monotonic() + a.duration if a.duration else None
        printed = 0
        while s.rclpy.ok():
            s.rclpy.spin_once(s.node, timeout_sec=0.05)
            now = time.monotonic()
            if now - last_print >= 1.0:
                last_print = now
                if len(stamps) >= 2:
                    import numpy as np
                    d = np.diff(stamps)
                    print(f'average rate: {1.0 / d.mean():.3f}\n\tmin: {d.min():.3f}s max: {d.max():.3f}s '
                          f'std dev: {d.std():.5f}s window: {len(stamps)}', flush=True)
                    printed += 1
                else:
                    print('no new messages', flush=True)
            if end and now > end:
                break
        return 0 if printed else 1
    except KeyboardInterrupt:
        return 0
    finally:
        s.close()


def cmd_topic_pub(a):
    cls = import_type(a.type)
    values = parse_yaml_values(a.values)
    msg = set_fields(cls(), values)
    from rclpy.qos import QoSProfile
    s = Session()
    try:
        pub = s.node.create_publisher(cls, _resolve(a.topic), QoSProfile(depth=10))
        times = 1 if a.once else a.times
        period = 1.0 / a.rate if a.rate > 0 else 1.0
        # Give subscribers a moment to match (SHM discovery can take ~1 s).
        end = time.monotonic() + a.wait_matching
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            s.spin_for(0.1)
        n = 0
        while s.rclpy.ok():
            print(f'publishing #{n + 1}: {type(msg).__module__.split(".")[0]}.msg.{type(msg).__name__}'
                  f'({", ".join(f"{k}={v!r}" for k, v in msg_to_data(msg).items())})\n', flush=True)
            pub.publish(msg)
            n += 1
            if times and n >= times:
                s.spin_for(0.3)
                break
            s.spin_for(period)
    except KeyboardInterrupt:
        pass
    finally:
        s.close()
    return 0


def cmd_service_list(a):
    s = Session()
    try:
        s.discover(a.spin_time)
        for name, types in sorted(s.node.get_service_names_and_types()):
            if _own(name):
                continue
            print(f"{name} [{', '.join(types)}]" if a.show_types else name)
    finally:
        s.close()
    return 0


def _wait_service_type(s, name, timeout):
    end = time.monotonic() + timeout
    while True:
        for n, types in s.node.get_service_names_and_types():
            if n == name and types:
                return types[0]
        if time.monotonic() > end:
            return None
        s.spin_for(0.1)


def cmd_service_type(a):
    s = Session()
    try:
        typ = _wait_service_type(s, _resolve(a.service), a.spin_time + 2)
        if typ is None:
            raise CliError(f"Unknown service '{_resolve(a.service)}'")
        print(typ)
    finally:
        s.close()
    return 0


def cmd_service_call(a):
    cls = import_type(a.type, 'srv')
    if not hasattr(cls, 'Request'):
        raise CliError(f"The passed type '{a.type}' is not a service type")
    values = parse_yaml_values(a.values)
    req = set_fields(cls.Request(), values)
    s = Session()
    try:
        name = _resolve(a.service)
        cli = s.node.create_client(cls, name)
        wait_for_service(cli, name, a.wait)
        print(f'requester: making request: {type_name_of(cls)}_Request\n' + _indent(to_yaml(msg_to_data(req))))
        fut = cli.call_async(req)
        end = time.monotonic() + a.timeout
        while not fut.done():
            s.rclpy.spin_once(s.node, timeout_sec=0.1)
            if time.monotonic() > end:
                raise CliError(f"No response from '{name}' within {a.timeout} s")
        resp = fut.result()
        print('response:')
        sys.stdout.write(to_yaml(msg_to_data(resp)))
        sys.stdout.flush()
    except KeyboardInterrupt:
        return 130
    finally:
        s.close()
    return 0


def wait_for_service(cli, name, limit_s, hint_after_s=10.0):
    """Wait for the service as the real `ros2 service call` does: say
    'waiting for service to become available...' when it is not there yet,
    then wait (limit_s <= 0: without a limit, like the real command). After
    hint_after_s a note on stderr says what is waited for; after limit_s a
    CliError says the service is not there."""
    if cli.service_is_ready():
        return
    print('waiting for service to become available...', flush=True)
    start = time.monotonic()
    hinted = False
    while not cli.wait_for_service(timeout_sec=0.25):
        waited = time.monotonic() - start
        if limit_s > 0 and waited >= limit_s:
            raise CliError(f"Service '{name}' not available after {limit_s:g} s: no node offers it "
                           f'(is the node running, or still starting up? see: ros2 service list)')
        if not hinted and waited >= hint_after_s:
            hinted = True
            more = f'up to {limit_s:g} s' if limit_s > 0 else 'until it appears (Ctrl-C stops)'
            print(f"ros2: still waiting for service '{name}' after {waited:.0f} s, {more}", file=sys.stderr,
                  flush=True)


def _indent(text, pre='  '):
    return ''.join(pre + line + '\n' for line in text.splitlines())


def cmd_node_list(a):
    s = Session()
    try:
        s.discover(a.spin_time)
        names = set()
        for n, ns in s.node.get_node_names_and_namespaces():
            if _own(n):
                continue
            names.add((ns.rstrip('/') + '/' + n) if ns != '/' else '/' + n)
        for n in sorted(names):
            print(n)
    finally:
        s.close()
    return 0


def _interface_file(pkg, kind, typ):
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        share = get_package_share_directory(pkg)
    except PackageNotFoundError:
        raise CliError(f"Unknown package '{pkg}'") from None
    path = os.path.join(share, kind, typ + '.' + kind)
    if not os.path.isfile(path):
        raise CliError(f"Could not find the interface '{pkg}/{kind}/{typ}'")
    return path


_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'}


def _expand(lines, pkg, depth, out):
    for line in lines:
        out.append('\t' * depth + line)
        code = line.split('#', 1)[0].strip()
        if not code or '=' in code.split()[0] or len(code.split()) < 2:
            continue
        ftype = code.split()[0]
        base = ftype.split('[')[0]
        if base.split('<')[0] in _PRIMITIVES:
            continue
        if '/' in base:
            p, t = base.split('/')[0], base.split('/')[-1]
        else:
            p, t = pkg, base
        if p == 'builtin_interfaces' or t in ('Time', 'Duration') and p == pkg == 'builtin_interfaces':
            pass
        try:
            path = _interface_file(p, 'msg', t)
        except CliError:
            continue
        with open(path) as f:
            sub = [ln.rstrip('\n') for ln in f if ln.strip() and not ln.lstrip().startswith('#')]
        _expand(sub, p, depth + 1, out)


def cmd_interface_show(a):
    pkg, kind, typ = split_type(a.type, 'msg')
    import_type(a.type, kind)  # validates that it is built, with a clear error
    path = _interface_file(pkg, kind, typ)
    with open(path) as f:
        lines = [ln.rstrip('\n') for ln in f]
    out = []
    _expand(lines, pkg, 0, out)
    print('\n'.join(out))
    return 0


def cmd_interface_list(a):
    from ament_index_python import get_resources
    from ament_index_python.packages import get_package_share_directory
    for pkg in sorted(get_resources('rosidl_interfaces')):
        if a.package and pkg != a.package:
            continue
        share = get_package_share_directory(pkg)
        for kind in ('msg', 'srv', 'action'):
            d = os.path.join(share, kind)
            if os.path.isdir(d):
                for f in sorted(os.listdir(d)):
                    if f.endswith('.' + kind):
                        print(f'    {pkg}/{kind}/{f[:-len(kind) - 1]}')
    return 0


# --------------------------------------------------------------------------
# param: through each node's standard rcl_interfaces parameter services
# (<node>/list_parameters, get_parameters, set_parameters, describe_parameters)
# --------------------------------------------------------------------------
PARAM_TYPE_NAMES = {0: 'not set', 1: 'boolean', 2: 'integer', 3: 'double', 4: 'string', 5: 'byte array',
                    6: 'boolean array', 7: 'integer array', 8: 'double array', 9: 'string array'}
# (label, ParameterValue field) per type, as the real `ros2 param get` prints them
PARAM_VALUE_LABELS = {1: ('Boolean value is:', 'bool_value'), 2: ('Integer value is:', 'integer_value'),
                      3: ('Double value is:', 'double_value'), 4: ('String value is:', 'string_value'),
                      5: ('Byte values are:', 'byte_array_value'), 6: ('Boolean values are:', 'bool_array_value'),
                      7: ('Integer values are:', 'integer_array_value'),
                      8: ('Double values are:', 'double_array_value'),
                      9: ('String values are:', 'string_array_value')}


def _node_full_name(name):
    return name if name.startswith('/') else '/' + name


def _node_names(s):
    out = set()
    for n, ns in s.node.get_node_names_and_namespaces():
        if not _own(n):
            out.add((ns.rstrip('/') + '/' + n) if ns != '/' else '/' + n)
    return out


def _wait_for_node(s, full_name, timeout):
    """True once `full_name` is in the graph (spinning up to `timeout` s)."""
    end = time.monotonic() + timeout
    while full_name not in _node_names(s):
        if time.monotonic() > end:
            return False
        s.spin_for(0.1)
    return True


def _param_call(s, full_name, srv_name, srv_cls, request, timeout):
    """Call <node>/<srv_name>; CliError naming the service if it does not answer."""
    name = f'{full_name}/{srv_name}'
    cli = s.node.create_client(srv_cls, name)
    if not cli.wait_for_service(timeout_sec=timeout):
        raise CliError(f"Node '{full_name}' has no parameter service '{name}' (started without "
                       'parameter services?)')
    fut = cli.call_async(request)
    end = time.monotonic() + timeout
    while not fut.done():
        s.rclpy.spin_once(s.node, timeout_sec=0.1)
        if time.monotonic() > end:
            raise CliError(f"No response from '{name}' within {timeout:g} s")
    return fut.result()


def _param_session(a):
    """A session and the absolute node name, or CliError('Node not found')."""
    s = Session()
    full = _node_full_name(a.node_name)
    if not _wait_for_node(s, full, a.spin_time):
        s.close()
        raise CliError('Node not found')
    return s, full


def parameter_value_from_string(text):
    """rcl_interfaces/ParameterValue of a command-line value, typed as the real
    CLI does: YAML ('true' boolean, '3' integer, '3.0' double, '[1, 2]' array,
    anything else a string)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue
    v = ParameterValue()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = text
    if isinstance(data, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, data
    elif isinstance(data, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, data
    elif isinstance(data, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, data
    elif isinstance(data, list) and data and all(isinstance(x, bool) for x in data):
        v.type, v.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, data
    elif isinstance(data, list) and data and all(isinstance(x, int) and not isinstance(x, bool) for x in data):
        v.type, v.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, data
    elif isinstance(data, list) and data and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                 for x in data):
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in data]
    elif isinstance(data, list) and data and all(isinstance(x, str) for x in data):
        v.type, v.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, data
    else:
        v.type, v.string_value = ParameterType.PARAMETER_STRING, text
    return v


def cmd_param_list(a):
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    s = Session()
    try:
        if a.node_name:
            full = _node_full_name(a.node_name)
            if not _wait_for_node(s, full, a.spin_time):
                raise CliError('Node not found')
            nodes = [full]
        else:
            s.discover(a.spin_time)
            services = {n for n, _ in s.node.get_service_names_and_types()}
            nodes = sorted(n for n in _node_names(s) if f'{n}/list_parameters' in services)
        for full in nodes:
            req = ListParameters.Request(prefixes=list(a.param_prefixes))
            try:
                names = sorted(_param_call(s, full, 'list_parameters', ListParameters, req,
                                           a.timeout).result.names)
                types = {}
                if a.param_type:
                    d = _param_call(s, full, 'describe_parameters', DescribeParameters,
                                    DescribeParameters.Request(names=names), a.timeout)
                    types = {x.name: PARAM_TYPE_NAMES.get(x.type, str(x.type)) for x in d.descriptors}
            except CliError as e:
                if a.node_name:
                    raise
                # like the real CLI: one node that does not answer does not hide the others
                print(f"Exception while calling service of node '{full}': {e}", file=sys.stderr)
                continue
            if not a.node_name:
                print(f'{full}:')
            for n in names:
                print(f'  {n} (type: {types[n]})' if a.param_type else f'  {n}')
    finally:
        s.close()
    return 0


def cmd_param_get(a):
    from rcl_interfaces.srv import GetParameters
    s, full = _param_session(a)
    try:
        resp = _param_call(s, full, 'get_parameters', GetParameters,
                           GetParameters.Request(names=[a.parameter_name]), a.timeout)
        if not resp.values:
            raise CliError('Parameter not set')
        pv = resp.values[0]
        if pv.type == 0:
            print('Parameter not set.')
            return 0
        if pv.type not in PARAM_VALUE_LABELS:
            raise CliError(f"Unknown parameter type '{pv.type}'")
        label, field = PARAM_VALUE_LABELS[pv.type]
        value = getattr(pv, field)
        if pv.type >= 5:
            value = list(value)
        print(value if a.hide_type else f'{label} {value}')
    finally:
        s.close()
    return 0


def cmd_param_set(a):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    if len(a.params_and_values) % 2:
        raise CliError('Parameters must be provided as name/value pairs: name value [name value ...]. '
                       f'Got {len(a.params_and_values)} argument(s).')
    pairs = list(zip(a.params_and_values[::2], a.params_and_values[1::2]))
    s, full = _param_session(a)
    failed = False
    try:
        params = [Parameter(name=n, value=parameter_value_from_string(v)) for n, v in pairs]
        resp = _param_call(s, full, 'set_parameters', SetParameters, SetParameters.Request(parameters=params),
                           a.timeout)
        for (name, _), r in zip(pairs, resp.results):
            msg = 'Set parameter successful' if r.successful else 'Setting parameter failed'
            if r.reason:
                msg += ': ' + r.reason
            line = f'{name}: {msg}' if len(pairs) > 1 else msg
            print(line, file=sys.stdout if r.successful else sys.stderr)
            failed |= not r.successful
    finally:
        s.close()
    return 1 if failed else 0


def cmd_param_describe(a):
    from rcl_interfaces.srv import DescribeParameters
    s, full = _param_session(a)
    try:
        resp = _param_call(s, full, 'describe_parameters', DescribeParameters,
                           DescribeParameters.Request(names=list(a.parameter_names)), a.timeout)
        for d in resp.descriptors:
            print('Parameter name:', d.name)
            print('  Type:', PARAM_TYPE_NAMES.get(d.type, str(d.type)))
            if d.description:
                print('  Description:', d.description)
            print('  Constraints:')
            if d.read_only:
                print('    Read only: true')
            ranges = list(d.floating_point_range) + list(d.integer_range)
            if ranges:
                print('    Min value:', ranges[0].from_value)
                print('    Max value:', ranges[0].to_value)
                if ranges[0].step:
                    print('    Step:', ranges[0].step)
            if d.additional_constraints:
                print('    Additional constraints:', d.additional_constraints)
    finally:
        s.close()
    return 0


def cmd_run(a):
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    for pre in prefixes:
        exe = os.path.join(pre, 'lib', a.package, a.executable)
        if os.path.isfile(exe) and os.access(exe, os.X_OK):
            os.execv(exe, [exe] + a.args)
    raise CliError(f"No executable '{a.executable}' found in package '{a.package}'")


def build_parser():
    p = argparse.ArgumentParser(prog='ros2', description='ros2 command subset (bottleflip ros2cli_lite)')
    sub = p.add_subparsers(dest='verb', required=True)

    topic = sub.add_parser('topic').add_subparsers(dest='cmd', required=True)
    t = topic.add_parser('list')
    t.add_argument('-t', '--show-types', action='store_true')
    t.add_argument('--spin-time', type=float, default=5.0)
    t.set_defaults(func=cmd_topic_list)
    t = topic.add_parser('info')
    t.add_argument('topic')
    t.add_argument('-v', '--verbose', action='store_true')
    t.add_argument('--spin-time', type=float, default=5.0)
    t.set_defaults(func=cmd_topic_info)
    t = topic.add_parser('echo')
    t.add_argument('topic')
    t.add_argument('type', nargs='?')
    t.add_argument('--once', action='store_true')
    t.add_argument('--times', type=int, default=0)
    t.add_argument('--field')
    t.add_argument('--no-arr', action='store_true')
    t.add_argument('--timeout', type=float, default=10.0,
                   help='seconds to wait for the topic to appear (and, with --once, for a message)')
    t.set_defaults(func=cmd_topic_echo, timeout_after_first=None)
    t = topic.add_parser('hz')
    t.add_argument('topic')
    t.add_argument('--window', '-w', type=int, default=10000)
    t.add_argument('--duration', type=float, default=0.0, help='stop after this many seconds (0 = Ctrl-C)')
    t.set_defaults(func=cmd_topic_hz)
    t = topic.add_parser('pub')
    t.add_argument('topic')
    t.add_argument('type')
    t.add_argument('values', nargs='?', default='{}')
    t.add_argument('-1', '--once', action='store_true')
    t.add_argument('-t', '--times', type=int, default=0)
    t.add_argument('-r', '--rate', type=float, default=1.0)
    t.add_argument('--wait-matching', type=float, default=2.0)
    t.set_defaults(func=cmd_topic_pub)

    service = sub.add_parser('service').add_subparsers(dest='cmd', required=True)
    t = service.add_parser('list')
    t.add_argument('-t', '--show-types', action='store_true')
    t.add_argument('--spin-time', type=float, default=5.0)
    t.set_defaults(func=cmd_service_list)
    t = service.add_parser('type')
    t.add_argument('service')
    t.add_argument('--spin-time', type=float, default=5.0)
    t.set_defaults(func=cmd_service_type)
    t = service.add_parser('call')
    t.add_argument('service')
    t.add_argument('type')
    t.add_argument('values', nargs='?', default='{}')
    t.add_argument('--wait', type=float, default=0.0,
                   help='give up after this many seconds without the service (default 0: wait until it '
                        'appears, like the real ros2 service call)')
    t.add_argument('--timeout', type=float, default=600.0, help='seconds to wait for the response')
    t.set_defaults(func=cmd_service_call)

    node = sub.add_parser('node').add_subparsers(dest='cmd', required=True)
    t = node.add_parser('list')
    t.add_argument('--spin-time', type=float, default=5.0)
    t.set_defaults(func=cmd_node_list)

    iface = sub.add_parser('interface').add_subparsers(dest='cmd', required=True)
    t = iface.add_parser('show')
    t.add_argument('type')
    t.set_defaults(func=cmd_interface_show)
    t = iface.add_parser('list')
    t.add_argument('package', nargs='?')
    t.set_defaults(func=cmd_interface_list)

    param = sub.add_parser('param').add_subparsers(dest='cmd', required=True)
    t = param.add_parser('list')
    t.add_argument('node_name', nargs='?')
    t.add_argument('--param-prefixes', nargs='+', default=[])
    t.add_argument('--param-type', action='store_true')
    t.set_defaults(func=cmd_param_list)
    t = param.add_parser('get')
    t.add_argument('node_name')
    t.add_argument('parameter_name')
    t.add_argument('--hide-type', action='store_true')
    t.set_defaults(func=cmd_param_get)
    t = param.add_parser('set')
    t.add_argument('node_name')
    t.add_argument('params_and_values', nargs='+', metavar='name value')
    t.set_defaults(func=cmd_param_set)
    t = param.add_parser('describe')
    t.add_argument('node_name')
    t.add_argument('parameter_names', nargs='+')
    t.set_defaults(func=cmd_param_describe)
    for t in param.choices.values():
        t.add_argument('--spin-time', type=float, default=5.0, help='seconds to wait for the node to appear')
        t.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the parameter service')

    t = sub.add_parser('run')
    t.add_argument('package')
    t.add_argument('executable')
    t.add_argument('args', nargs=argparse.REMAINDER)
    t.set_defaults(func=cmd_run)
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CliError as e:
        print(f'ros2: error: {e}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
