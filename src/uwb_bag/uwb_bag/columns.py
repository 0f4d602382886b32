"""Fields of fixed-layout messages as numpy columns, read from and written into serialised bytes.

Deserialising a bag's messages one Python object at a time costs ≈ 10 µs each (rosbags), half
of reading a UTIL flight, and serialising the estimate as much again. But IMU, TDOA, pose,
odometry and innovation messages hold fixed-size fields and strings (frame ids): among
messages whose strings have the same lengths, every field sits at the same offset. So
messages are laid side by side as one (n, length) byte array, and each field is read or
written as one strided column.

The offsets come from the type's definition (the bag's own, from the reader's typestore),
for ROS 1 serialisation (packed, little-endian) and for CDR (little-endian, each primitive
aligned to its size from the end of the 4-byte encapsulation header), with each string's
length read from the message itself. A type with a sequence, big-endian CDR, or a message
too short for its layout is not read here (`bulk_columns` returns None) and is deserialised
message by message instead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from rosbags.typesys.store import Nodetype

CDR_HEADER_BYTES = 4
CDR_LITTLE_ENDIAN = (0x00, 0x01)  # encapsulation kind: plain CDR, little-endian
_PRIMITIVES = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
               "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
               "float32": "<f4", "float64": "<f8"}
_STRING_PREFIX = np.dtype("<u4")


class _NotLaidOutError(Exception):
    """The message's layout is not one this module reads."""


class FieldLayout:
    """Where each primitive field (and fixed array of primitives) of `msgtype` lies in the
    serialised message `raw` (uint8 array), whose strings' lengths it reads from `raw`.
    `offsets[path] = (offset, dtype, count)`; `string_prefixes`: offset of each string's
    length, and the length; `size`: the message's size without end padding."""

    def __init__(self, fielddefs: Mapping, msgtype: str, raw: np.ndarray, *, cdr: bool) -> None:
        self.offsets: dict[str, tuple[int, np.dtype, int]] = {}
        self.string_prefixes: list[tuple[int, int]] = []
        self._fielddefs, self._raw, self._cdr = fielddefs, raw, cdr
        self._start = CDR_HEADER_BYTES if cdr else 0
        self.size = self._walk(msgtype, "", self._start)

    def _align(self, offset: int, size: int) -> int:
        """CDR aligns a primitive to its size, counted from the end of the encapsulation header."""
        if not self._cdr:
            return offset
        return self._start + -(-(offset - self._start) // size) * size

    def _walk(self, msgtype: str, prefix: str, offset: int) -> int:
        """The offset past the fields of `msgtype` laid from `offset`."""
        for name, (nodetype, detail) in self._fielddefs[msgtype][1]:
            path = prefix + name
            if nodetype == Nodetype.NAME:
                offset = self._walk(detail, path + ".", offset)
            elif nodetype == Nodetype.BASE and detail[0] == "string":
                offset = self._align(offset, _STRING_PREFIX.itemsize)
                if offset + _STRING_PREFIX.itemsize > len(self._raw):
                    raise _NotLaidOutError
                length = int(self._raw[offset:offset + _STRING_PREFIX.itemsize].view(_STRING_PREFIX)[0])
                self.string_prefixes.append((offset, length))
                offset += _STRING_PREFIX.itemsize + length
            elif nodetype == Nodetype.BASE:
                offset = self._primitive(path, detail[0], 1, offset)
            elif nodetype == Nodetype.ARRAY and detail[0][0] == Nodetype.BASE and detail[0][1][0] in _PRIMITIVES:
                offset = self._primitive(path, detail[0][1][0], detail[1], offset)
            else:
                raise _NotLaidOutError
        return offset

    def _primitive(self, path: str, type_name: str, count: int, offset: int) -> int:
        dtype = np.dtype(_PRIMITIVES[type_name])
        offset = self._align(offset, dtype.itemsize)
        self.offsets[path] = (offset, dtype, count)
        return offset + dtype.itemsize * count

    def fits(self, length: int) -> bool:
        """Whether a message of `length` bytes has this layout: exactly, or in CDR padded at
        the end to a multiple of 4 (as some DDS implementations write it)."""
        return length == self.size or (self._cdr and self.size < length < self.size + 4 and length % 4 == 0)

    def shared_by(self, rows: np.ndarray) -> np.ndarray:
        """Which of `rows` (messages of this one's length) have strings of the same lengths."""
        same = np.ones(len(rows), dtype=bool)
        for offset, length in self.string_prefixes:
            same &= rows[:, offset:offset + _STRING_PREFIX.itemsize].copy().view(_STRING_PREFIX)[:, 0] == length
        return same


def bulk_columns(raws: Sequence[bytes], fielddefs: Mapping, msgtype: str, fields: Sequence[str], *,
                 cdr: bool) -> dict[str, np.ndarray] | None:
    """Each of `fields` (dotted paths to primitives) of every message in `raws` (all of type
    `msgtype`), in order, as float64; None when a message is not laid out as this module
    reads (KeyError for a field the type lacks)."""
    columns = {field: np.empty(len(raws)) for field in fields}
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
    for length in np.unique(lengths).tolist():
        indices = np.flatnonzero(lengths == length)
        group = np.frombuffer(b"".join([raws[index] for index in indices.tolist()]), dtype=np.uint8)
        group = group.reshape(len(indices), length)
        if cdr and not (length >= CDR_HEADER_BYTES and np.all(group[:, :2] == CDR_LITTLE_ENDIAN)):
            return None
        while len(indices):  # one layout at a time: the first message's, and all that share it
            try:
                layout = FieldLayout(fielddefs, msgtype, group[0], cdr=cdr)
            except _NotLaidOutError:
                return None
            if not layout.fits(length):
                return None
            members = layout.shared_by(group)
            for field in fields:
                offset, dtype, _ = layout.offsets[field]
                columns[field][indices[members]] = (
                    group[members, offset:offset + dtype.itemsize].copy().view(dtype)[:, 0])
            indices, group = indices[~members], group[~members]
    return columns


def bulk_serialised(template: bytes, fielddefs: Mapping, msgtype: str, columns: Mapping[str, np.ndarray], *,
                    cdr: bool) -> np.ndarray:
    """(n, length) bytes: n copies of the serialised message `template` with each field of
    `columns` (path → n values, or (n, count) for an array field) set to its row's value,
    converted to the field's type as a serialiser would (values must be representable)."""
    raw = np.frombuffer(template, dtype=np.uint8)
    try:
        layout = FieldLayout(fielddefs, msgtype, raw, cdr=cdr)
    except _NotLaidOutError:
        raise ValueError(f"{msgtype} is not laid out as bulk serialisation writes it") from None
    count = len(next(iter(columns.values()))) if columns else 0
    rows = np.tile(raw, (count, 1))
    for field, values in columns.items():
        offset, dtype, items = layout.offsets[field]
        typed = np.ascontiguousarray(np.asarray(values).reshape(count, items), dtype=dtype)
        rows[:, offset:offset + dtype.itemsize * items] = typed.view(np.uint8).reshape(count, -1)
    return rows
