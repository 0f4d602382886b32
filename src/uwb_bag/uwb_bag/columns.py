"""Fields of fixed-layout messages read in bulk from their serialised bytes, as numpy columns.

Deserialising a bag's messages one Python object at a time costs ≈ 10 µs each (rosbags), half
of reading a UTIL flight. But IMU, TDOA and pose messages hold fixed-size fields and one
string (the header's frame_id): among the messages of one serialised length, every field sits
at the same offset. So the messages of a topic are grouped by length, each group laid side by
side as one (n, length) byte array, and each wanted field read as one strided column.

The offsets come from the bag's own definition of the type (the reader's typestore), for ROS 1
serialisation (packed, little-endian) and for CDR (little-endian, each primitive aligned to its
size from the end of the 4-byte encapsulation header). A type with a sequence or a second
string, big-endian CDR, or a group whose string length prefix disagrees with its length is not
read here (`bulk_columns` returns None) and is deserialised message by message instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from rosbags.typesys.store import Nodetype

CDR_HEADER_BYTES = 4
CDR_LITTLE_ENDIAN = (0x00, 0x01)  # encapsulation kind: plain CDR, little-endian
_PRIMITIVES = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
               "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
               "float32": "<f4", "float64": "<f8"}


class _NotFixedError(Exception):
    """The type's layout depends on more than one length: read it message by message."""


class FieldLayout:
    """Where each primitive field of a type lies in a message whose one string is
    `string_length` bytes long (its length prefix's value)."""

    def __init__(self, fielddefs: dict, msgtype: str, string_length: int, *, cdr: bool) -> None:
        self.offsets: dict[str, tuple[int, np.dtype]] = {}
        self.string_prefix_offset: int | None = None
        self._fielddefs, self._cdr, self._string_length = fielddefs, cdr, string_length
        start = CDR_HEADER_BYTES if cdr else 0
        self.size = start + self._walk(msgtype, "", 0)
        if cdr:
            self.offsets = {path: (offset + start, dtype) for path, (offset, dtype) in self.offsets.items()}
            if self.string_prefix_offset is not None:
                self.string_prefix_offset += start

    def _align(self, offset: int, size: int) -> int:
        return -(-offset // size) * size if self._cdr else offset

    def _walk(self, msgtype: str, prefix: str, offset: int) -> int:
        """The offset past the fields of `msgtype` laid from `offset`; records each primitive's."""
        for name, (nodetype, detail) in self._fielddefs[msgtype][1]:
            path = prefix + name
            if nodetype == Nodetype.NAME:
                offset = self._walk(detail, path + ".", offset)
            elif nodetype == Nodetype.BASE and detail[0] == "string":
                if self.string_prefix_offset is not None:
                    raise _NotFixedError
                offset = self._align(offset, 4)
                self.string_prefix_offset = offset
                offset += 4 + self._string_length
            elif nodetype == Nodetype.BASE:
                dtype = np.dtype(_PRIMITIVES[detail[0]])
                offset = self._align(offset, dtype.itemsize)
                self.offsets[path] = (offset, dtype)
                offset += dtype.itemsize
            elif (nodetype == Nodetype.ARRAY and detail[0][0] == Nodetype.BASE
                  and detail[0][1][0] in _PRIMITIVES):
                itemsize = np.dtype(_PRIMITIVES[detail[0][1][0]]).itemsize
                offset = self._align(offset, itemsize) + itemsize * detail[1]
            else:
                raise _NotFixedError
        return offset


def bulk_columns(raws: Sequence[bytes], fielddefs: dict, msgtype: str, fields: Sequence[str], *,
                 cdr: bool) -> dict[str, np.ndarray] | None:
    """Each of `fields` (dotted paths to primitives) of every message in `raws` (all of type
    `msgtype`), in order, as float64; None when the type or a message is not laid out as this
    module reads (KeyError for a field the type lacks)."""
    try:
        probe = FieldLayout(fielddefs, msgtype, 0, cdr=cdr)
    except _NotFixedError:
        return None
    columns = {field: np.empty(len(raws)) for field in fields}
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
    for length in np.unique(lengths).tolist():
        indices = np.flatnonzero(lengths == length)
        group = np.frombuffer(b"".join([raws[index] for index in indices.tolist()]), dtype=np.uint8)
        group = group.reshape(len(indices), length)
        if cdr and not (length >= CDR_HEADER_BYTES and np.all(group[:, :2] == CDR_LITTLE_ENDIAN)):
            return None
        subgroups = _by_string_length(group, probe)
        if subgroups is None:
            return None
        for string_length, members in subgroups:
            layout = probe if string_length is None else FieldLayout(fielddefs, msgtype, string_length, cdr=cdr)
            if not _fits(layout, length, cdr):
                return None
            rows = group[members]
            for field in fields:
                offset, dtype = layout.offsets[field]
                columns[field][indices[members]] = rows[:, offset:offset + dtype.itemsize].copy().view(dtype)[:, 0]
    return columns


def _by_string_length(group: np.ndarray, probe: FieldLayout):
    """(string length, row indices) of the messages of one length: padding lets strings of
    different lengths give messages of the same length in CDR. (None, all): no string; None:
    messages too short to hold the string's length."""
    prefix = probe.string_prefix_offset
    if prefix is None:
        return [(None, slice(None))]
    if group.shape[1] < prefix + 4:
        return None
    string_lengths = group[:, prefix:prefix + 4].copy().view("<u4")[:, 0]
    return [(string_length, np.flatnonzero(string_lengths == string_length))
            for string_length in np.unique(string_lengths).tolist()]


def _fits(layout: FieldLayout, length: int, cdr: bool) -> bool:
    """Whether a message of `length` bytes has `layout`: exactly, or in CDR padded at the end
    to a multiple of 4 (as some DDS implementations write it)."""
    return length == layout.size or (cdr and layout.size < length < layout.size + 4 and length % 4 == 0)
