"""The vehicle file mutated at every leaf, through `falco check-config` (cli.main).

config/falco4.yaml is read as data; one leaf (a number, a string, a boolean, a list
element) is replaced by a hostile value, deleted, or given an unknown sibling; the
result is written as a file and checked. The property: exit 0, or exit 2 with one
line on stderr, shorter than the loader's bound, that names the key (the mutated
one, or for a check across keys one whose message names the mutated key); never a
traceback, never a hang. Every leaf gets four mutations in turn (test_every_leaf);
hypothesis then draws any leaf with any mutation, including the ones that need raw
text: 5000 levels of nesting, non-UTF-8 bytes, a 5000-digit integer.
"""
from __future__ import annotations

import copy
import re

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adv_util import VEHICLE_TEXT, assert_clean, run_cli
from falco_fsw import config

BASE = yaml.safe_load(VEHICLE_TEXT)
PLACEHOLDER = "ZZPLACEHOLDERZZ"          # a plain scalar the dumper writes unquoted


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    else:
        yield path


LEAVES = list(_leaves(BASE))


def key_of(path) -> str:
    """The key path as the loader writes it: a.b[0].c"""
    out = ""
    for part in path:
        out = f"{out}[{part}]" if isinstance(part, int) else (f"{out}.{part}" if out else part)
    return out


def _base(key: str) -> str:
    return re.sub(r"\[\d+\]", "", key)


# kind -> (the value put in the tree, the raw text that replaces the placeholder, or None)
RAW = {
    "deep": "[" * 5000 + "]" * 5000,
    "int5000": "9" * 5000,
    "int400": "-" + "7" * 400,
    "surrogate": '"\\ud800"',           # a lone surrogate, by YAML's own escape
    "non_utf8": None,                     # bytes, see _file
    "anchor_bomb": None,                  # see _file
}
VALUES = {
    "str": "not a number", "empty_str": "", "list": [1, 2], "empty_list": [], "map": {"a": 1}, "null": None,
    "true": True, "false": False, "nan": float("nan"), "inf": float("inf"), "-inf": float("-inf"),
    "1e308": 1e308, "-1e308": -1e308, "tiny": 1e-300, "zero": 0, "-1": -1, "int2^64": 2 ** 64,
    "long_str": "x" * 100_000, "control_str": "a\nb\x1b[2J\x00",
}
KINDS = sorted(set(VALUES) | set(RAW) | {"delete", "unknown_key", "negate", "scale"})


def _mutate(kind: str, path, scale: int = 0):
    """(tree, key path the error must concern) after one mutation at path."""
    tree = copy.deepcopy(BASE)
    parent = tree
    for part in path[:-1]:
        parent = parent[part]
    last = path[-1]
    if kind == "delete":
        del parent[last]
        return tree, key_of(path if isinstance(parent, dict) else path[:-1])
    if kind == "unknown_key":
        if isinstance(parent, dict):
            parent["zz_unknown_key"] = 1
            return tree, key_of(path[:-1] + ("zz_unknown_key",))
        parent.append(parent[-1])          # a list one element longer
        return tree, key_of(path[:-1])
    old = parent[last]
    if kind == "negate":
        parent[last] = -old if isinstance(old, (int, float)) and not isinstance(old, bool) else "-"
    elif kind == "scale":
        num = old if isinstance(old, (int, float)) and not isinstance(old, bool) else 1
        parent[last] = num * 10 ** scale if scale >= 0 else num * 10.0 ** scale
    elif kind in VALUES:
        parent[last] = copy.deepcopy(VALUES[kind])
    else:
        parent[last] = PLACEHOLDER
    return tree, key_of(path)


def _file(tmp_path, kind: str, tree) -> object:
    text = yaml.dump(tree, Dumper=yaml.CSafeDumper, allow_unicode=True)
    p = tmp_path / "vehicle.yaml"
    if kind == "non_utf8":
        p.write_bytes(text.encode().replace(PLACEHOLDER.encode(), b"\xff\xfe caf\xe9"))
    elif kind == "anchor_bomb":
        p.write_text(text.replace(PLACEHOLDER, "[" + ", ".join(["&a0 [lol, lol, lol, lol, lol, lol, lol, lol]"]
                                                              + [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 8) + "]"
                                                                 for i in range(1, 8)]) + "]"),
                     encoding="utf-8")
    else:
        p.write_text(text.replace(PLACEHOLDER, RAW.get(kind) or ""), encoding="utf-8")
    return p


_ERROR = re.compile(r"falco: configuration error: (?P<source>.+?): (?P<key>\S+): got ")


def check(tmp_path, kind: str, path, scale: int = 0) -> None:
    tree, concerned = _mutate(kind, path, scale)
    p = _file(tmp_path, kind, tree)
    what = f"{kind}{scale or ''} at {key_of(path)}"
    rc, out, err = run_cli(["check-config", str(p)], label=what)
    assert_clean(rc, out, err, what=what)
    if rc == 0:
        return
    line = err.strip()
    assert len(line) <= len("falco: configuration error: ") + config.MAX_MESSAGE_CHARS, what
    m = _ERROR.match(line)
    assert m, f"{what}: message without a key: {line!r}"
    named = m.group("key")
    if kind == "non_utf8":
        assert named == "<document>" and "UTF-8" in line, f"{what}: {line!r}"
        return
    # the key named, or a check across keys whose expectation names the mutated key
    assert _base(concerned) in _base(line), f"{what}: {line!r} does not name {concerned}"


def test_the_vehicle_file_itself_loads():
    rc, out, err = run_cli(["check-config", "config/falco4.yaml"])
    assert rc == 0 and not err


@pytest.mark.parametrize("i", range(len(LEAVES)), ids=[key_of(p) for p in LEAVES])
def test_every_leaf(tmp_path, i):
    """Four mutations per leaf, the kinds cycled so that each leaf meets a wrong type,
    a non-finite number, a huge one, and its deletion."""
    path = LEAVES[i]
    wrong = ("str", "list", "map", "null", "true", "empty_list")[i % 6]
    nonfinite = ("nan", "inf", "-inf")[i % 3]
    huge = ("int400", "int5000", "1e308", "-1e308", "int2^64")[i % 5]
    for kind in (wrong, nonfinite, huge, "delete"):
        check(tmp_path, kind, path)


@settings(max_examples=200, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(i=st.integers(0, len(LEAVES) - 1), kind=st.sampled_from(KINDS), scale=st.integers(-320, 320))
def test_any_leaf_any_mutation(tmp_path, i, kind, scale):
    check(tmp_path, kind, LEAVES[i], scale)
