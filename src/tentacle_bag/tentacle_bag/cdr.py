"""CDR layouts that never change: fast serialisation by template, fast reading as numpy columns."""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from .store import BagError


# The numbers whose offsets in a CDR message are found by marking them (CdrTemplate, FixedLayout):
# their dtype, a marker value unlikely elsewhere in a message, and the step between markers.
_MARKED = {"float64": ("<f8", 1234.5678901, 0.125), "float32": ("<f4", 4321.375, 0.125),
           "int32": ("<i4", 0x13579BDF, 1), "uint32": ("<u4", 0x2468ACE1, 1),
           "int64": ("<i8", 0x0123456789ABCDEF, 1), "uint64": ("<u8", 0x0FEDCBA987654321, 1)}


class CdrTemplate:
    """
    Fast CDR for a message whose layout never changes.

    Fast CDR for a message whose layout never changes: rosbags' bytes for a prototype,
    with the fields that vary patched in place.

    ``build(**values)`` makes the message from the varying fields (every string and
    sequence length fixed by ``build`` itself); ``formats`` gives each field's struct format
    ('<i', '<I', '<f', '<d'). Offsets are found by serialising the prototype with marker
    values; the template is then checked against rosbags on a second message and refused
    if any byte differs. About ten times faster than ``serialize_cdr`` per message, which
    is most of an in-process experiment's time.
    """

    _MARKERS = {fmt: _MARKED[kind][1] for fmt, kind in
                (("<i", "int32"), ("<I", "uint32"), ("<f", "float32"), ("<d", "float64"))}

    def __init__(self, store: Typestore, msgtype: str, build: Callable[..., object],
                 formats: dict[str, str]):
        self._serialize = lambda **v: bytes(store.serialize_cdr(build(**v), msgtype))
        markers = {}
        for k, (name, fmt) in enumerate(formats.items()):
            base = self._MARKERS[fmt]
            markers[name] = base + k * (1 if fmt in ("<i", "<I") else 0.125)
        template = self._serialize(**markers)
        self._fields = []
        for name, fmt in formats.items():
            # A float field may be stored negated by ``build`` (a message convention's sign).
            placed = []
            for sign in (1, -1) if fmt in ("<f", "<d") else (1,):
                packed = struct.pack(fmt, sign * markers[name])
                offset = template.find(packed)
                if offset >= 0 and template.find(packed, offset + 1) < 0:
                    placed.append((offset, sign))
            if not placed:
                raise BagError(f"{msgtype}: cannot place field '{name}' in its CDR template")
            self._fields.append((name, struct.Struct(fmt), *placed[0]))
        self._template = template
        probe = {name: (7 + k if fmt in ("<i", "<I") else 0.5 + k) for k,
                 (name, fmt) in enumerate(formats.items())}
        if self.serialize(**probe) != self._serialize(**probe):
            raise BagError(f"{msgtype}: its CDR layout depends on the values; no template")

    def serialize(self, **values) -> bytes:
        out = bytearray(self._template)
        for name, packer, offset, sign in self._fields:
            packer.pack_into(out, offset, sign * values[name])
        return bytes(out)


class FixedLayout:
    """
    The numbers of a topic whose messages share one CDR layout, read with numpy as columns.

    rosbags deserialises a message in tens of microseconds of Python, and a 2-hour FORC bag
    holds over a million. A bench topic's messages differ only in their numbers (frame ids,
    sender names and sequence lengths stay), so the offset of every number is found once, by
    serialising the first message with marker values, and every message is read at those
    offsets. ``decode`` refuses (returns None) a topic whose messages differ anywhere else, in
    length or in any other byte; rosbags then reads it as before.
    """

    def __init__(self, store: Typestore, msgtype: str, first: bytes):
        self._store = store
        message = store.deserialize_cdr(first, msgtype)
        self._count = 0
        markers: dict[str, tuple[np.ndarray, bool]] = {}  # path -> (marker values, is a sequence)
        marked = self._mark(message, msgtype, "", markers)
        template = bytes(store.serialize_cdr(marked, msgtype))
        if len(template) != len(first) or first[1] != 1:  # little-endian CDR only
            raise BagError(f"{msgtype}: no fixed layout")
        # path -> (offset, dtype, number of values, is a sequence)
        self.fields: dict[str, tuple[int, np.dtype, int, bool]] = {}
        for path, (values, sequence) in markers.items():
            offsets = [template.find(v.tobytes()) for v in values.reshape(-1)]
            if any(o < 0 or template.find(v.tobytes(), o + 1) >= 0 for v,
                   o in zip(values.reshape(-1), offsets)):
                raise BagError(f"{msgtype}: cannot place '{path}'")
            if any(b - a != values.dtype.itemsize for a, b in zip(offsets, offsets[1:])):
                raise BagError(f"{msgtype}: '{path}' is not contiguous")
            self.fields[path] = (offsets[0] if offsets else 0, values.dtype, len(offsets),
                                 sequence)
        self._fixed = np.ones(len(first), dtype=bool)
        for offset, dtype, count, _ in self.fields.values():
            self._fixed[offset:offset + dtype.itemsize * count] = False
        # The layout must read the first message exactly as rosbags does.
        for path, column in self.decode([first]).items():
            expected = np.asarray(field_value(message, path), dtype=column.dtype)
            if column[0].tobytes() != expected.tobytes():
                raise BagError(f"{msgtype}: '{path}' reads {column[0]} at its offset, rosbags "
                               f"{expected}")

    def _mark(self, message, msgtype: str, prefix: str, markers: dict) -> object:
        """Return a copy of ``message`` with every readable number a distinct marker."""
        changes = {}
        for name, (node, spec) in self._store.fielddefs[msgtype][1]:
            path = f"{prefix}{name}"
            value = getattr(message, name)
            if node == Nodetype.NAME:
                changes[name] = self._mark(value, spec, path + ".", markers)
            elif node == Nodetype.BASE and spec[0] in _MARKED:
                marker = self._markers(spec[0], 1)
                markers[path] = (marker, False)
                changes[name] = marker[0].item()
            elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and spec[0][0] != Nodetype.BASE:
                raise BagError(f"{msgtype}: '{path}' holds messages")
            elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and spec[0][1][0] in _MARKED:
                marker = self._markers(spec[0][1][0], len(value))
                markers[path] = (marker, True)
                changes[name] = marker
        return dataclasses.replace(message, **changes)

    def _markers(self, kind: str, count: int) -> np.ndarray:
        dtype, base, step = _MARKED[kind]
        values = np.array([base + step * (self._count + k) for k in range(count)], dtype=dtype)
        self._count += count
        return values

    def decode(self, payloads: list[bytes]) -> dict[str, np.ndarray] | None:
        """
        Decode every number of every payload as columns.

        Every number of every payload as columns (n values, or n x count for a sequence),
        or None if a payload differs from the first anywhere but in its numbers.
        """
        size = len(self._fixed)
        if any(len(p) != size for p in payloads):
            return None
        table = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size)
        if not (table[:, self._fixed] == table[0, self._fixed]).all():
            return None
        columns = {}
        for path, (offset, dtype, count, sequence) in self.fields.items():
            block = np.ascontiguousarray(table[:,
                                               offset:offset + dtype.itemsize * count]).view(dtype)
            columns[path] = block.reshape(len(payloads), count) if sequence else block[:, 0]
        return columns


def field_value(message: object, path: str) -> object:
    """Return a message's field by its dotted path (``header.stamp.sec``)."""
    for name in path.split("."):
        message = getattr(message, name)
    return message
