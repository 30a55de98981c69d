"""The FBX node tree: binary FBX (versions 7.0-7.7) and ASCII FBX to nodes and back.

An FBX file is a tree of named nodes, each holding a list of typed values
("properties") and child nodes. Binary records (the format Autodesk's SDK
writes, as documented by the Blender and ufbx projects):

- header: ``Kaydara FBX Binary  \\0``, ``\\x1a\\x00``, the version (uint32, 7400 = 7.4);
- node: end offset, value count, value bytes (uint32 each before 7.5, uint64
  from 7.5), the name length (uint8) and name, the values, the children, and
  a record of zeros closing a child list;
- values: ``C`` bool, ``Y`` int16, ``I`` int32, ``L`` int64, ``F`` float32,
  ``D`` float64, ``S`` string, ``R`` raw bytes (uint32 length first), and
  arrays ``b i l f d`` (count, encoding 0 raw / 1 zlib, byte length, data);
- footer: a 16-byte code, zero padding to 16 bytes, the version, 120 zeros and a
  16-byte magic.

Everything is little-endian. Arrays come back as numpy arrays, strings as
``str`` (object names hold ``\\x00\\x01`` between name and class).
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from formats import bounds

MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
FOOTER_MAGIC = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
ARRAY = {"f": np.dtype("<f4"), "d": np.dtype("<f8"), "i": np.dtype("<i4"), "l": np.dtype("<i8"), "b": np.dtype("u1")}
SCALAR = {"Y": "<h", "C": "<?", "I": "<i", "F": "<f", "D": "<d", "L": "<q"}
COMPRESS_FROM = 128  # arrays of at least this many bytes are written zlib-compressed, as the SDK does


class NodeError(ValueError):
    """A file that is not a well-formed FBX node tree; ``offset`` is the byte (binary) or
    ``line`` the line (ASCII) where it went wrong."""

    def __init__(self, message: str, offset: int | None = None, line: int | None = None):
        self.offset, self.line = offset, line
        super().__init__(message if offset is None else f"at byte {offset}: {message}")


@dataclass
class Node:
    """One FBX node: its name, its values and its children."""

    name: str
    props: list = field(default_factory=list)
    children: list = field(default_factory=list)

    def find(self, name: str) -> "Node | None":
        """The first child called ``name``."""
        return next((c for c in self.children if c.name == name), None)

    def all(self, name: str) -> list:
        """Every child called ``name``."""
        return [c for c in self.children if c.name == name]

    def value(self, name: str, default=None):
        """The first value of the first child called ``name`` (an array inflated)."""
        c = self.find(name)
        if c is None or not c.props:
            return default
        return c.props[0].inflate() if isinstance(c.props[0], Packed) else c.props[0]


class Packed:
    """An array value of a binary file, kept as the file stores it until asked for: a
    reader inflates only the arrays it uses (animation keys), never a mesh's. Inflating
    is bounded by the declared length and by the file's ``bounds.inflate_budget``."""

    __slots__ = ("kind", "count", "encoding", "raw", "budget", "at")

    def __init__(self, kind: str, count: int, encoding: int, raw: memoryview, budget: list, at: int):
        self.kind, self.count, self.encoding, self.raw, self.budget, self.at = kind, count, encoding, raw, budget, at

    def __len__(self) -> int:
        return self.count

    def inflate(self) -> np.ndarray:
        dtype = ARRAY[self.kind]
        size = self.count * dtype.itemsize
        if self.encoding == 0:
            raw = bytes(self.raw)
        else:
            if size > bounds.ZLIB_RATIO * len(self.raw) + 64:
                raise NodeError(f"an array declares {self.count:,} values, more than its {len(self.raw):,} "
                                "compressed bytes can hold", self.at)
            if size > self.budget[0]:
                raise NodeError(f"an array of {self.count:,} values would inflate past what mocap inflates from "
                                f"a file this size ({self.budget[0]:,} bytes left)", self.at)
            z = zlib.decompressobj()
            try:
                raw = z.decompress(self.raw, size)
                more = z.unconsumed_tail or (not z.eof and z.decompress(b"", 1))
            except zlib.error as e:
                raise NodeError(f"its compressed array does not decompress ({e})", self.at) from None
            if more:
                raise NodeError(f"a compressed array holds more than its declared {self.count:,} values", self.at)
        self.budget[0] -= len(raw)
        if len(raw) != size:
            raise NodeError(f"an array of {self.count:,} values holds {len(raw)} bytes", self.at)
        return np.frombuffer(raw, dtype=dtype)  # read-only, over the inflated bytes: no second copy


def is_binary(data: bytes) -> bool:
    return data[:len(MAGIC)] == MAGIC


def version(data: bytes) -> int:
    """The version number of a binary FBX (7400 for 7.4)."""
    return struct.unpack_from("<I", data, len(MAGIC))[0]


# -- binary reading -------------------------------------------------------------


def parse_binary(data: bytes) -> tuple[int, list[Node]]:
    """The version and the top-level nodes of a binary FBX file's bytes; arrays stay
    ``Packed`` (``Node.value`` inflates them)."""
    if len(data) < len(MAGIC) + 4 or not is_binary(data):
        raise NodeError("not a binary FBX file (no 'Kaydara FBX Binary' header)", 0)
    ver = version(data)
    wide = ver >= 7500
    head = struct.Struct("<QQQB" if wide else "<IIIB")
    nodes, at = [], len(MAGIC) + 4
    budget = [bounds.inflate_budget(len(data))]
    view = memoryview(data)
    while True:
        node, at = _node(view, at, head, budget, 0)
        if node is None:
            return ver, nodes
        nodes.append(node)


def _node(data, at: int, head: struct.Struct, budget: list, depth: int):
    if at + head.size > len(data):
        raise NodeError("the file is cut off (a node record reaches past the end)", at)
    end, count, length, name_len = head.unpack_from(data, at)
    if end == 0:  # the record of zeros that closes a list of nodes
        return None, at + head.size
    start = at
    at += head.size
    if end > len(data) or end <= at:
        raise NodeError(f"the file is cut off (a node ends at byte {end} of {len(data)})", start)
    if depth > bounds.MAX_NESTING:
        raise NodeError(f"nodes nest more than {bounds.MAX_NESTING} deep (FBX files nest a few levels)", start)
    name = bytes(data[at:at + name_len]).decode("ascii", "replace")
    at += name_len
    props_end = at + length
    if props_end > end:
        raise NodeError(f"node {name!r}: its values reach past the node's end", start)
    props = []
    for _ in range(count):
        value, at = _value(data, at, props_end, name, budget)
        props.append(value)
    if at != props_end:
        raise NodeError(f"node {name!r}: its values do not fill their {length} bytes", start)
    children = []
    while at < end:
        child, at = _node(data, at, head, budget, depth + 1)
        if child is None:
            break
        children.append(child)
    if at != end:
        raise NodeError(f"node {name!r}: its children do not end where the node does", start)
    return Node(name, props, children), end


def _value(data, at: int, limit: int, node: str, budget: list):
    kind = chr(data[at]) if at < limit else "?"
    at += 1
    if kind in SCALAR:
        fmt = SCALAR[kind]
        size = struct.calcsize(fmt)
        if at + size > limit:
            raise NodeError(f"node {node!r}: a value is cut off", at)
        return struct.unpack_from(fmt, data, at)[0], at + size
    if kind in "SR":
        if at + 4 > limit:
            raise NodeError(f"node {node!r}: a string is cut off", at)
        (n,) = struct.unpack_from("<I", data, at)
        raw = data[at + 4:at + 4 + n]
        if at + 4 + n > limit:
            raise NodeError(f"node {node!r}: a string of {n} bytes reaches past its node", at)
        return (bytes(raw).decode("utf-8", "replace") if kind == "S" else bytes(raw)), at + 4 + n
    if kind in ARRAY:
        if at + 12 > limit:
            raise NodeError(f"node {node!r}: an array header is cut off", at)
        n, encoding, size = struct.unpack_from("<III", data, at)
        raw = data[at + 12:at + 12 + size]
        if at + 12 + size > limit:
            raise NodeError(f"node {node!r}: an array of {size} bytes reaches past its node", at)
        if encoding not in (0, 1):
            raise NodeError(f"node {node!r}: unknown array encoding {encoding}", at)
        if encoding == 0 and size != n * ARRAY[kind].itemsize:
            raise NodeError(f"node {node!r}: an array of {n} values holds {size} bytes", at)
        return Packed(kind, n, encoding, raw, budget, at), at + 12 + size
    raise NodeError(f"node {node!r}: unknown value type {kind!r}", at - 1)


# -- binary writing -------------------------------------------------------------


def encode_binary(nodes: list[Node], ver: int, footer_code: bytes) -> bytes:
    """A binary FBX file of version ``ver`` holding ``nodes``; ``footer_code`` (16 bytes)
    must match the header's FileId/CreationTime pair, as the SDK writes them."""
    wide = ver >= 7500
    head = struct.Struct("<QQQB" if wide else "<IIIB")
    out = bytearray(MAGIC + struct.pack("<I", ver))
    for node in nodes:
        _encode(out, node, head)
    out += b"\0" * head.size
    out += footer_code
    out += b"\0" * (16 - len(out) % 16 or 16)
    out += struct.pack("<I", ver) + b"\0" * 120 + FOOTER_MAGIC
    return bytes(out)


def _encode(out: bytearray, node: Node, head: struct.Struct) -> None:
    start = len(out)
    out += b"\0" * head.size
    name = node.name.encode("ascii")
    out += name
    props_start = len(out)
    for v in node.props:
        _encode_value(out, v)
    props_len = len(out) - props_start
    for child in node.children:
        _encode(out, child, head)
    if node.children or not node.props:
        out += b"\0" * head.size
    head.pack_into(out, start, len(out), len(node.props), props_len, len(name))


def _encode_value(out: bytearray, v) -> None:
    if isinstance(v, bool):
        out += b"C" + struct.pack("<?", v)
    elif isinstance(v, int):
        out += b"I" + struct.pack("<i", v) if -2 ** 31 <= v < 2 ** 31 else b"L" + struct.pack("<q", v)
    elif isinstance(v, float):
        out += b"D" + struct.pack("<d", v)
    elif isinstance(v, str):
        raw = v.encode("utf-8")
        out += b"S" + struct.pack("<I", len(raw)) + raw
    elif isinstance(v, bytes):
        out += b"R" + struct.pack("<I", len(v)) + v
    elif isinstance(v, Int64):
        out += b"L" + struct.pack("<q", v.value)
    elif isinstance(v, Packed):
        _encode_value(out, v.inflate())
    elif isinstance(v, np.ndarray):
        kind = next(k for k, d in ARRAY.items() if d == v.dtype.newbyteorder("<"))
        raw = np.ascontiguousarray(v, dtype=ARRAY[kind]).tobytes()
        encoding = 0
        if len(raw) >= COMPRESS_FROM:
            raw, encoding = zlib.compress(raw, 1), 1
        out += kind.encode() + struct.pack("<III", len(v), encoding, len(raw)) + raw
    else:
        raise TypeError(f"cannot write {type(v).__name__} as an FBX value")


@dataclass(frozen=True)
class Int64:
    """A value written as ``L`` (int64) even when it is small (object ids, times)."""

    value: int


# -- ASCII reading --------------------------------------------------------------

_TOKEN = re.compile(rb'\s*(?:;[^\n]*\n\s*)*(?:("(?:[^"\\]|\\.)*")|([A-Za-z_][\w|-]*\s*:)|([-+]?(?:\d+\.?\d*|\.\d+)'
                    rb'(?:[eE][-+]?\d+)?)|(\*\d+)|([{},])|([A-Za-z_][\w|]*))')


def parse_ascii(data: bytes) -> list[Node]:
    """The top-level nodes of an ASCII FBX file: ``Name: value, value, ... { children }``;
    ``*N { a: v,v,... }`` arrays come back as float64 or int64 numpy arrays."""
    tokens = _tokens(data)
    root = Node("")
    stack = [root]
    current = None  # the node whose values are being read
    i = 0
    while i < len(tokens):
        kind, text, line = tokens[i]
        if kind == "key":
            current = Node(text)
            stack[-1].children.append(current)
        elif kind == "open":
            if current is None:
                raise NodeError("'{' without a node before it", line=line)
            if len(stack) > bounds.MAX_NESTING:
                raise NodeError(f"nodes nest more than {bounds.MAX_NESTING} deep (FBX files nest a few levels)",
                                line=line)
            stack.append(current)
            current = None
        elif kind == "close":
            if len(stack) == 1:
                raise NodeError("'}' without a node to close", line=line)
            stack.pop()
            current = None
        elif kind == "array":
            if current is None or i + 2 >= len(tokens) or tokens[i + 1][0] != "open" or tokens[i + 2][0] != "key":
                raise NodeError("expected '*N { a: values }'", line=line)
            j = i + 3
            values = []
            while j < len(tokens) and tokens[j][0] in ("number", "comma"):
                if tokens[j][0] == "number":
                    values.append(tokens[j][1])
                j += 1
            if j >= len(tokens) or tokens[j][0] != "close":
                raise NodeError("an array without its closing '}'", line=line)
            current.props.append(_number_array(values))
            i = j
        elif kind in ("number", "string", "word"):
            if current is None:
                raise NodeError(f"a value ({text!r}) outside a node", line=line)
            current.props.append(text)
        i += 1
    if len(stack) != 1:
        raise NodeError(f"the file ends inside node {stack[-1].name!r} (a '}}' is missing)", line=tokens[-1][2])
    return root.children


def _tokens(data: bytes) -> list[tuple[str, object, int]]:
    out, at, line = [], 0, 1
    n = len(data)
    while at < n:
        m = _TOKEN.match(data, at)
        if m is None:
            rest = data[at:].lstrip()
            if not rest or rest.startswith(b";"):
                break
            line += data.count(b"\n", at, n - len(rest))
            raise NodeError(f"unexpected text {rest[:20]!r}", line=line)
        line += data.count(b"\n", at, m.start(m.lastindex))
        s, key, num, arr, punct, word = m.groups()
        if s is not None:
            out.append(("string", s[1:-1].decode("utf-8", "replace").replace("&quot;", '"'), line))
        elif key is not None:
            out.append(("key", key[:-1].strip().decode(), line))
        elif num is not None:
            v = float(num) if any(c in num for c in b".eE") else int(num)
            out.append(("number", v, line))
        elif arr is not None:
            out.append(("array", int(arr[1:]), line))
        elif punct is not None:
            out.append(({b"{": "open", b"}": "close", b",": "comma"}[punct], punct.decode(), line))
        else:
            out.append(("word", word.decode(), line))
        line += data.count(b"\n", m.start(m.lastindex), m.end())
        at = m.end()
    return out


def _number_array(values: list) -> np.ndarray:
    if all(isinstance(v, int) for v in values):
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=np.float64)


def parse(data: bytes) -> tuple[int | None, list[Node]]:
    """The version (None for ASCII) and top-level nodes of an FBX file's bytes."""
    if is_binary(data):
        return parse_binary(data)
    if data[:len(MAGIC) - 1] == MAGIC[:-1]:
        raise NodeError("a big-endian binary FBX (old PowerPC-era tools): not read; re-export it", len(MAGIC) - 1)
    if data.lstrip()[:1] not in (b";", b"F") and b"FBXHeaderExtension" not in data[:4096]:
        raise NodeError("not an FBX file (neither the binary header nor ASCII FBX nodes)", 0)
    return None, parse_ascii(data)
