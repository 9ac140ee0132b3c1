"""MCAP bags: written with BagWriter from CDR bytes, read back with the
standard readers (mcap, mcap_ros2's decoder from the schema text alone)."""
import pytest
from rclpy.serialization import serialize_message

from bottleflip_viz.bag_file import BagWriter, format_summary, message_definition, summarize


def test_message_definition_appends_nested_types_once():
    d = message_definition('sensor_msgs/msg/JointState')
    assert d.startswith('# This is a message that holds data to describe the state of a set of torque controlled')
    assert d.count('MSG: std_msgs/Header') == 1 and d.count('MSG: builtin_interfaces/Time') == 1
    assert 'float64[] position' in d
    ours = message_definition('bottleflip_interfaces/msg/ThrowOutcome')
    assert 'MSG: bottleflip_interfaces/ReleaseState' in ours and 'MSG: geometry_msgs/Twist' in ours


def test_unknown_type_names_it():
    with pytest.raises(FileNotFoundError, match='nopkg/msg/Nope'):
        message_definition('nopkg/msg/Nope')


def test_round_trip_through_standard_readers(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from bottleflip_interfaces.msg import ThrowOutcome
    from sensor_msgs.msg import JointState
    path = str(tmp_path / 'sub' / 'b.mcap')
    w = BagWriter(path)
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    w.add_topic('/outcome', 'bottleflip_interfaces/msg/ThrowOutcome')
    for i in range(5):
        js = JointState(name=['a', 'b'], position=[0.1 * i, -0.2 * i])
        js.header.stamp.sec, js.header.stamp.nanosec = 10, i * 1000
        w.write('/joint_states', 10 * 10 ** 9 + i * 10 ** 7, serialize_message(js))
    o = ThrowOutcome(success=True, landing_error=0.0123, failure_reason='')
    o.release_actual.flips = 1
    w.write('/outcome', 11 * 10 ** 9, serialize_message(o))
    w.close()
    s = summarize(path)
    assert s.topics['/joint_states'].count == 5 and s.topics['/outcome'].count == 1
    assert s.topics['/joint_states'].first_ns == 10 * 10 ** 9
    assert s.duration_s == pytest.approx(1.0)
    assert 'Topic: /outcome | Type: bottleflip_interfaces/msg/ThrowOutcome | Count: 1' in format_summary(s)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        got = [(ch.topic, m.log_time, ros) for _s, ch, m, ros in reader.iter_decoded_messages()]
    js_msgs = [r for t, _, r in got if t == '/joint_states']
    assert [list(m.position) for m in js_msgs] == [[0.1 * i, -0.2 * i] for i in range(5)]
    assert js_msgs[3].header.stamp.nanosec == 3000
    out = next(r for t, _, r in got if t == '/outcome')
    assert out.success and out.landing_error == 0.0123 and out.release_actual.flips == 1


def test_write_on_undeclared_topic_fails(tmp_path):
    w = BagWriter(str(tmp_path / 'b.mcap'))
    with pytest.raises(KeyError):
        w.write('/nope', 0, b'')
    w.close()
