"""Fast CDR for the lockstep messages, whose variable parts (names, frame ids) are fixed.

A layout is written once like the CDR serializer writes it (little endian, alignment from the
start of the payload after the 4-byte encapsulation header). Encoding patches the stamp and
the doubles into a copy of the template; decoding checks every constant item (sequence
counts, string lengths and characters, not the padding, which writers may leave unzeroed) and
returns None when the message does not have the layout: the caller then deserializes it the
normal way. In this rclpy, building and converting Python message objects costs more per
lockstep step than the physics (bench/lockstep.py).

Encoding joins the template's constant pieces with the stamp and each block's float64 bytes
(numpy's tobytes, not one struct item per double: 2.4 against 5.6 us for a JointState). The
bytes it returns are `Cdr`, which remembers its layout: in one process (the intra-process
bus), the same message decoded by several subscribers is decoded once, and a layout with the
same template skips the constant checks (the bytes are its own encoding).
"""

from dataclasses import dataclass, field
import struct
from typing import Optional

import numpy as np

from adept_common.timebase import NANOSECONDS

ENCAPSULATION = b'\x00\x01\x00\x00'    # CDR little endian
_STAMP = struct.Struct('<iI')


@dataclass
class _Writer:
    buffer: bytearray = field(default_factory=lambda: bytearray(ENCAPSULATION))
    constants: list = field(default_factory=list)

    def align(self, size: int) -> None:
        self.buffer += bytes((-(len(self.buffer) - len(ENCAPSULATION))) % size)

    def stamp(self) -> int:
        self.align(4)
        offset = len(self.buffer)
        self.buffer += bytes(_STAMP.size)
        return offset

    def count(self, value: int) -> None:
        self.align(4)
        item = struct.pack('<I', value)
        self.constants.append((len(self.buffer), item))
        self.buffer += item

    def string(self, text: str) -> None:
        data = text.encode() + b'\x00'
        self.count(len(data))
        self.constants.append((len(self.buffer), data))
        self.buffer += data

    def doubles(self, n: int) -> int:
        if n:
            self.align(8)
        offset = len(self.buffer)
        self.buffer += bytes(8 * n)
        return offset


class Cdr(bytes):
    """CDR bytes from FixedLayout.encode: remembers its layout, stamp and blocks' bytes.

    Once decoded, also the values: read-only arrays over the blocks' own bytes objects
    (not views of these bytes, see FixedLayout.decode).
    """

    layout = None
    stamp_ns = None
    blocks = None
    decoded = None


class FixedLayout:
    """Encoder/decoder of one message layout: a stamp and named blocks of doubles."""

    def __init__(self, writer: _Writer, stamp_offset: int, blocks: dict) -> None:
        self.template = bytes(writer.buffer)
        # Adjacent constant items compared as one run (a JointState's 14 items are 4 runs):
        # decoding checks every constant byte, in fewer comparisons.
        runs = []
        for offset, item in writer.constants:
            if runs and runs[-1][0] + len(runs[-1][1]) == offset:
                runs[-1] = (runs[-1][0], runs[-1][1] + item)
            else:
                runs.append((offset, item))
        self.constants = tuple(runs)
        self.stamp_offset = stamp_offset
        self.blocks = dict(blocks)          # name -> (offset, count)
        # The variable items in offset order, and the template's bytes before each of them.
        items = sorted([(stamp_offset, _STAMP.size, None)]
                       + [(offset, 8 * count, name) for name, (offset, count)
                          in self.blocks.items() if count])
        self._pieces, position = [], 0
        for offset, size, name in items:
            self._pieces.append((self.template[position:offset], name, size))
            position = offset + size
        self._tail = self.template[position:]

    def encode(self, stamp_ns: int, **values) -> Cdr:
        """Serialize a message with this stamp and these doubles (every block given)."""
        parts, blocks = [], {}
        stamp_ns = int(stamp_ns)
        for constant, name, size in self._pieces:
            parts.append(constant)
            if name is None:
                parts.append(_STAMP.pack(*divmod(stamp_ns, NANOSECONDS)))
                continue
            block = np.asarray(values[name], '<f8')
            if block.nbytes != size or block.ndim != 1:
                raise ValueError(f'{name}: {size // 8} doubles expected, got shape '
                                 f'{block.shape}')
            blocks[name] = block.tobytes()
            parts.append(blocks[name])
        parts.append(self._tail)
        data = Cdr(b''.join(parts))
        data.layout, data.stamp_ns, data.blocks = self, stamp_ns, blocks
        return data

    def decode(self, data: bytes) -> Optional[tuple]:
        """Return (stamp_ns, {block: float64 array}) if the message has this layout, else None.

        The arrays are read-only: views of the bytes, or for bytes from encode() views of
        the blocks' bytes that encode kept, made once for every layout with the same
        template (the intra-process bus's subscribers share them).
        """
        if type(data) is Cdr and (data.layout is self
                                  or data.layout.template == self.template):
            if data.decoded is None:
                # Views of the blocks' own bytes objects, not of data: a view's base (data)
                # is invisible to the garbage collector, and data -> values -> data would
                # never be freed (every message of the one-process graph was kept: 6.5 MB/s).
                blocks = data.blocks
                data.decoded = data.stamp_ns, {
                    name: np.frombuffer(blocks.get(name, b''), '<f8')
                    for name in self.blocks}
            return data.decoded[0], dict(data.decoded[1])
        if len(data) < len(self.template):     # serializers may append a few spare bytes
            return None
        for offset, expected in self.constants:
            if data[offset:offset + len(expected)] != expected:
                return None
        sec, nanosec = _STAMP.unpack_from(data, self.stamp_offset)
        return sec * NANOSECONDS + nanosec, {
            name: np.frombuffer(data, '<f8', count, offset)
            for name, (offset, count) in self.blocks.items()}


def _header(writer: _Writer, frame_id: str) -> int:
    stamp = writer.stamp()
    writer.string(frame_id)
    return stamp


def joint_state_layout(names: tuple, *, position: int, velocity: int, effort: int,
                       frame_id: str = '') -> FixedLayout:
    """sensor_msgs/JointState with these names and array lengths."""
    writer = _Writer()
    stamp = _header(writer, frame_id)
    writer.count(len(names))
    for name in names:
        writer.string(name)
    blocks = {}
    for block, count in (('position', position), ('velocity', velocity), ('effort', effort)):
        writer.count(count)
        blocks[block] = (writer.doubles(count), count)
    return FixedLayout(writer, stamp, blocks)


def wrench_stamped_layout(frame_id: str) -> FixedLayout:
    """geometry_msgs/WrenchStamped in this frame: block 'wrench' = force xyz, torque xyz."""
    writer = _Writer()
    stamp = _header(writer, frame_id)
    return FixedLayout(writer, stamp, {'wrench': (writer.doubles(6), 6)})


def clock_layout() -> FixedLayout:
    """rosgraph_msgs/Clock."""
    writer = _Writer()
    return FixedLayout(writer, writer.stamp(), {})
