"""The fast CDR layouts agree with rclpy's serializer both ways, and refuse other layouts."""

import gc
import math

from geometry_msgs.msg import WrenchStamped
from hypothesis import given, strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from adept_common.ros.fast_cdr import (Cdr, clock_layout, joint_state_layout,
                                       wrench_stamped_layout)
from adept_common.ros.messages import parse_joint_state, parse_wrench

pytestmark = pytest.mark.unit

NAMES = ('joint1', 'joint2', 'joint3', 'joint4')
STAMP_NS = 12 * 10 ** 9 + 345_678_901


def test_joint_state_encodes_what_rclpy_decodes():
    layout = joint_state_layout(NAMES, position=4, velocity=4, effort=4)
    data = layout.encode(STAMP_NS, position=[0.1, 1.5, -0.1, math.pi],
                         velocity=[1.0, 2.0, 3.0, 4.0], effort=[-5.0, 6.0, 51.0, 0.21])
    msg = deserialize_message(data, JointState)
    assert list(msg.name) == list(NAMES)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_678_901)
    assert list(msg.position) == [0.1, 1.5, -0.1, math.pi]
    assert list(msg.effort) == [-5.0, 6.0, 51.0, 0.21]


def test_joint_state_decodes_what_rclpy_encodes():
    layout = joint_state_layout(NAMES, position=0, velocity=0, effort=4)
    msg = JointState(name=list(NAMES), effort=[1.0, -2.0, 3.5, 0.25])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 999
    stamp, blocks = layout.decode(serialize_message(msg))
    assert stamp == 7 * 10 ** 9 + 999
    np.testing.assert_array_equal(blocks['effort'], [1.0, -2.0, 3.5, 0.25])
    assert blocks['position'].size == 0


def test_other_layouts_are_refused():
    layout = joint_state_layout(NAMES, position=0, velocity=0, effort=4)
    others = [JointState(name=['joint2', 'joint1', 'joint3', 'joint4'], effort=[0.0] * 4),
              JointState(name=list(NAMES), effort=[0.0] * 3),
              JointState(name=list(NAMES), position=[0.0] * 4, effort=[0.0] * 4),
              JointState(name=['joint1', 'joint2', 'joint3', 'jointX'], effort=[0.0] * 4)]
    for msg in others:
        assert layout.decode(serialize_message(msg)) is None, msg
    # same length, arrays moved between fields
    assert joint_state_layout(NAMES, position=4, velocity=0, effort=0).decode(
        serialize_message(JointState(name=list(NAMES), velocity=[0.0] * 4))) is None


def test_wrench_and_clock_round_trip():
    layout = wrench_stamped_layout('jr3_sensor')
    values = [1.0, -2.0, 3.0, 0.1, -0.2, 0.3]
    msg = deserialize_message(layout.encode(STAMP_NS, wrench=values), WrenchStamped)
    assert msg.header.frame_id == 'jr3_sensor'
    w = msg.wrench
    assert [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z] == values
    stamp, blocks = layout.decode(serialize_message(msg))
    assert stamp == STAMP_NS and list(blocks['wrench']) == values
    assert wrench_stamped_layout('base_link').decode(serialize_message(msg)) is None
    clock = deserialize_message(clock_layout().encode(STAMP_NS), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (12, 345_678_901)


def test_encoded_bytes_are_decoded_once_for_layouts_of_the_same_template():
    sender = joint_state_layout(NAMES, position=4, velocity=4, effort=4)
    reader = joint_state_layout(NAMES, position=4, velocity=4, effort=4)   # another node's
    data = sender.encode(STAMP_NS, position=[1.0, 2.0, 3.0, 4.0], velocity=np.zeros(4),
                         effort=np.arange(4.0))
    first = reader.decode(data)
    second = reader.decode(data)
    assert first[0] == second[0] == STAMP_NS
    assert second[1]['position'] is first[1]['position']         # decoded once
    second[1]['position'] = None                                  # a reader's own dict
    np.testing.assert_array_equal(reader.decode(data)[1]['position'], [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError):
        first[1]['effort'][0] = 1.0                               # read-only, shared
    # the same bytes through the middleware (plain bytes) decode the same
    stamp, blocks = reader.decode(bytes(data))
    assert stamp == STAMP_NS and list(blocks['effort']) == [0.0, 1.0, 2.0, 3.0]
    # a layout of another template still refuses them
    assert joint_state_layout(NAMES, position=4, velocity=4, effort=0).decode(data) is None
    assert joint_state_layout(('a', 'b', 'c', 'd'), position=4, velocity=4,
                              effort=4).decode(data) is None


doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(st.integers(-2**31 * 10**9, 2**31 * 10**9 - 1),
       st.lists(doubles, min_size=4, max_size=4), st.lists(doubles, min_size=6, max_size=6),
       st.booleans())
def test_bytes_from_encode_decode_like_the_same_bytes_off_the_wire(stamp, joints, wrench,
                                                                   with_effort):
    # In one process a reader decodes encode()'s Cdr from what encode kept, not from the
    # bytes: it must give what the bytes say, bit for bit (NaN payloads and signed zeros).
    for layout, values in (
            (joint_state_layout(NAMES, position=4, velocity=0, effort=4 if with_effort else 0),
             {'position': joints, 'velocity': [], 'effort': joints[::-1] if with_effort
              else []}),
            (wrench_stamped_layout('base_link'), {'wrench': wrench})):
        data = layout.encode(stamp, **values)
        own, wire = layout.decode(data), layout.decode(bytes(data))
        assert own[0] == wire[0] == stamp
        assert own[1].keys() == wire[1].keys()
        for name, array in own[1].items():
            assert array.tobytes() == wire[1][name].tobytes()
            assert not array.flags.writeable


def test_encoded_bytes_decoded_on_the_bus_are_freed():
    # The values a Cdr remembers once decoded must not be views of its own bytes: a numpy
    # array's base is invisible to the garbage collector, so the cycle bytes -> values ->
    # bytes was never freed (the one-process graph grew by 6.5 MB per second).
    sender = joint_state_layout(NAMES, position=4, velocity=4, effort=4)
    reader = joint_state_layout(NAMES, position=4, velocity=4, effort=4)

    def alive():
        gc.collect()
        return sum(type(o) is Cdr for o in gc.get_objects())

    before = alive()
    for k in range(2000):
        data = sender.encode(STAMP_NS + k, position=np.full(4, float(k)),
                             velocity=np.zeros(4), effort=np.zeros(4))
        assert reader.decode(data)[1]['position'][0] == k      # decoded and remembered
        assert reader.decode(data)[1]['position'][0] == k      # the remembered values
    del data
    assert alive() <= before


def test_encode_refuses_blocks_of_the_wrong_size():
    layout = joint_state_layout(NAMES, position=0, velocity=0, effort=4)
    with pytest.raises(ValueError, match='effort: 4 doubles expected'):
        layout.encode(STAMP_NS, effort=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        layout.encode(STAMP_NS, effort=np.zeros((2, 2)))


def test_parsed_messages_with_a_non_finite_value_are_refused():
    layout = joint_state_layout(NAMES, position=4, velocity=4, effort=4)
    good = layout.encode(STAMP_NS, position=np.zeros(4), velocity=np.zeros(4), effort=np.ones(4))
    assert parse_joint_state(layout, good, ('position', 'velocity'))[0] == STAMP_NS
    for bad in (math.nan, math.inf, -math.inf):
        data = layout.encode(STAMP_NS, position=[0.0, bad, 0.0, 0.0], velocity=np.zeros(4),
                             effort=np.ones(4))
        assert parse_joint_state(layout, data, ('position', 'velocity')) is None
        assert parse_joint_state(layout, data, ('velocity',)) is not None   # not asked for
        wrench = wrench_stamped_layout('jr3_sensor')
        assert parse_wrench(wrench, wrench.encode(STAMP_NS, wrench=[0.0] * 5 + [bad])) is None
