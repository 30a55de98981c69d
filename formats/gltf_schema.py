"""The parts of the glTF 2.0 schema mocap reads (nodes, skins, accessors, buffer views,
buffers, animations), checked before any of it is used: a document that breaks the
schema is one ``FormatError`` saying where and what was expected, never a Python
error about lists and dicts."""

from __future__ import annotations

import math

from formats.errors import FormatError

COMPONENTS = (5120, 5121, 5122, 5123, 5125, 5126)
TYPES = ("SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4")
INDEX_COMPONENTS = (5121, 5123, 5125)  # a sparse accessor's indices
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


def check(doc: dict, path) -> None:
    """Raise a FormatError at the first part of ``doc`` mocap reads that breaks the schema."""
    _Checker(doc, path).all()


class _Checker:
    def __init__(self, doc: dict, path):
        self.doc, self.path = doc, path

    def fail(self, where: str, expected: str, found) -> None:
        shown = repr(found)
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise FormatError(self.path, f"not a valid glTF document: {where}: expected {expected}, found {shown}")

    def array(self, key: str) -> list:
        value = self.doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
            self.fail(key, "a list of objects", value)
        return value

    def index(self, value, key: str, where: str, among: list | None = None) -> None:
        n = len(self.doc.get(key) or []) if among is None else len(among)
        if type(value) is not int or not 0 <= value < n:
            self.fail(where, f"an index into {key} (0 to {n - 1})" if n else f"an index into {key}, which is empty",
                      value)

    def integer(self, obj: dict, key: str, where: str, low: int = 0, high: int | None = None) -> None:
        if key in obj:
            v = obj[key]
            if type(v) is not int or v < low or (high is not None and v > high):
                self.fail(f"{where}.{key}", f"a whole number from {low}" + (f" to {high}" if high else ""), v)

    def numbers(self, obj: dict, key: str, count: int, where: str) -> None:
        if key in obj:
            v = obj[key]
            if not (isinstance(v, list) and len(v) == count and all(
                    type(x) in (int, float) and math.isfinite(x) for x in v)):
                self.fail(f"{where}.{key}", f"{count} finite numbers", v)

    def all(self) -> None:
        nodes, skins = self.array("nodes"), self.array("skins")
        for i, n in enumerate(nodes):
            where = f"nodes[{i}]"
            if "name" in n and not isinstance(n["name"], str):
                self.fail(f"{where}.name", "a string", n["name"])
            self.numbers(n, "matrix", 16, where)
            self.numbers(n, "rotation", 4, where)
            self.numbers(n, "translation", 3, where)
            self.numbers(n, "scale", 3, where)
        for i, s in enumerate(skins):
            joints = s.get("joints", [])
            if not isinstance(joints, list):
                self.fail(f"skins[{i}].joints", "a list of node indices", joints)
            for j in joints:
                self.index(j, "nodes", f"skins[{i}].joints")
            for key, kind in (("skeleton", "nodes"), ("inverseBindMatrices", "accessors")):
                if key in s:
                    self.index(s[key], kind, f"skins[{i}].{key}")
        for i, b in enumerate(self.array("buffers")):
            self.integer(b, "byteLength", f"buffers[{i}]")
            if "uri" in b and not isinstance(b["uri"], str):
                self.fail(f"buffers[{i}].uri", "a string", b["uri"])
        for i, v in enumerate(self.array("bufferViews")):
            self.index(v.get("buffer"), "buffers", f"bufferViews[{i}].buffer")
            self.integer(v, "byteOffset", f"bufferViews[{i}]")
            self.integer(v, "byteLength", f"bufferViews[{i}]")
            self.integer(v, "byteStride", f"bufferViews[{i}]", 4, 252)
        for i, a in enumerate(self.array("accessors")):
            self.accessor(a, f"accessors[{i}]")
        for i, anim in enumerate(self.array("animations")):
            self.animation(anim, f"animations[{i}]")

    def accessor(self, a: dict, where: str) -> None:
        if a.get("componentType") not in COMPONENTS:
            self.fail(f"{where}.componentType", "a glTF component type (5120-5126)", a.get("componentType"))
        if a.get("type") not in TYPES:
            self.fail(f"{where}.type", "SCALAR, VEC2-4 or MAT2-4", a.get("type"))
        if "count" not in a:
            self.fail(where, "a count", None)
        self.integer(a, "count", where)
        self.integer(a, "byteOffset", where)
        if "bufferView" in a:
            self.index(a["bufferView"], "bufferViews", f"{where}.bufferView")
        if "normalized" in a and not isinstance(a["normalized"], bool):
            self.fail(f"{where}.normalized", "true or false", a["normalized"])
        sparse = a.get("sparse")
        if sparse is not None:
            if not (isinstance(sparse, dict) and isinstance(sparse.get("indices"), dict)
                    and isinstance(sparse.get("values"), dict)):
                self.fail(f"{where}.sparse", "an object with count, indices and values", sparse)
            self.integer(sparse, "count", f"{where}.sparse", 1)
            for part in ("indices", "values"):
                self.index(sparse[part].get("bufferView"), "bufferViews", f"{where}.sparse.{part}.bufferView")
                self.integer(sparse[part], "byteOffset", f"{where}.sparse.{part}")
            if sparse["indices"].get("componentType") not in INDEX_COMPONENTS:
                self.fail(f"{where}.sparse.indices.componentType", "5121, 5123 or 5125",
                          sparse["indices"].get("componentType"))

    def animation(self, anim: dict, where: str) -> None:
        samplers, channels = anim.get("samplers", []), anim.get("channels", [])
        if not (isinstance(samplers, list) and all(isinstance(s, dict) for s in samplers)):
            self.fail(f"{where}.samplers", "a list of objects", samplers)
        if not (isinstance(channels, list) and all(isinstance(c, dict) for c in channels)):
            self.fail(f"{where}.channels", "a list of objects", channels)
        if "name" in anim and not isinstance(anim["name"], str):
            self.fail(f"{where}.name", "a string", anim["name"])
        for i, s in enumerate(samplers):
            self.index(s.get("input"), "accessors", f"{where}.samplers[{i}].input")
            self.index(s.get("output"), "accessors", f"{where}.samplers[{i}].output")
            if s.get("interpolation", "LINEAR") not in INTERPOLATIONS:
                self.fail(f"{where}.samplers[{i}].interpolation", "LINEAR, STEP or CUBICSPLINE", s.get("interpolation"))
        for i, c in enumerate(channels):
            self.index(c.get("sampler"), "samplers", f"{where}.channels[{i}].sampler", samplers)
            target = c.get("target")
            if not isinstance(target, dict) or not isinstance(target.get("path"), str):
                self.fail(f"{where}.channels[{i}].target", "an object with a path", target)
            if "node" in target:
                self.index(target["node"], "nodes", f"{where}.channels[{i}].target.node")
