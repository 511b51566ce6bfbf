"""A sweep config file as plain YAML data (name-keyed mappings, lists, numbers, text,
true/false, null), or one Refused naming the key and the problem.  The file and then
the node tree are checked first: no YAML shape ends in a traceback, a hang or no memory."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

# libyaml's parser if PyYAML has it: ~10x faster, and it refuses nesting past 1000 levels.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
# PyYAML builds some 100,000 values a second: this parses in seconds (~50,000 points).
MAX_FILE_BYTES = 2 * 1024 * 1024
# Any config fits in a few levels; aliases may repeat a part, not outgrow MAX_FILE_BYTES.
MAX_DEPTH = 32
MAX_NODES = 1_000_000
MAX_DIGITS = 1000

_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_TAG + t for t in ("str", "int", "float", "bool", "null")}
_CONTAINER_TAGS = {_TAG + "seq", _TAG + "map"}
_NOT_REGULAR = "is not a regular file (a FIFO, device or socket?)"


class Refused(Exception):
    """A part of a config that cannot be used: ``key`` is its dotted path ('' for the file),
    ``at`` the YAML node where it starts (if known); the caller adds which file it is."""

    def __init__(self, key: str, problem: str, at: yaml.Node | None = None) -> None:
        mark = at.start_mark if at is not None else None
        if mark:
            problem = f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
        self.key, self.problem = key, problem
        super().__init__(f"{key}: {problem}" if key else problem)


def read_yaml(path: Path) -> Any:
    """The plain data of a YAML file (None for an empty one); raises Refused."""
    try:
        info = os.stat(path)  # a FIFO or a device is refused before it is opened
        if stat.S_ISDIR(info.st_mode):
            raise Refused("", "is a folder, not a config file")
        if not stat.S_ISREG(info.st_mode):
            raise Refused("", _NOT_REGULAR)
        if info.st_size > MAX_FILE_BYTES:
            raise Refused("", f"is {info.st_size:,} bytes, more than a config may be")
        # O_NONBLOCK: should the path turn into a FIFO after the stat, open must not wait
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        with open(os.open(path, flags), "rb") as file:
            if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
                raise Refused("", _NOT_REGULAR)
            raw = file.read(MAX_FILE_BYTES + 1)  # a size of 0 (as in /proc) proves nothing
        if len(raw) > MAX_FILE_BYTES:
            raise Refused("", f"is more than {MAX_FILE_BYTES:,} bytes, more than a config may be")
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise Refused("", "no such file") from None
    except UnicodeDecodeError as error:
        raise Refused("", f"cannot be read: not UTF-8 text ({error.reason})") from None
    except (OSError, ValueError) as error:
        raise Refused("", f"cannot be read: {_reason(error)}") from None
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check(node, "", 0, frozenset(), {})
        return loader.construct_document(node)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise Refused("", f"{where}YAML syntax error: {problem}") from None
    except (RecursionError, MemoryError, ValueError, TypeError, OverflowError) as error:
        raise Refused("", f"cannot be parsed: {_reason(error)}") from None
    finally:
        loader.dispose()


def _check(node: yaml.Node, key: str, depth: int, parents: frozenset, sizes: dict) -> int:
    """How many values ``node`` holds once constructed, after checking what they are.
    ``sizes`` (by node id) checks each node once however often aliases repeat it."""
    if id(node) in sizes:
        return sizes[id(node)]
    if id(node) in parents:
        raise Refused(key, "an alias refers to a part that holds it", node)
    if depth > MAX_DEPTH:
        raise Refused(key, f"nested more than {MAX_DEPTH} levels deep", node)
    scalar = isinstance(node, yaml.ScalarNode)
    if node.tag == _TAG + "timestamp":
        raise Refused(key, f"{_short(node.value)} reads as a date: quote it if it is text", node)
    if node.tag not in (_SCALAR_TAGS if scalar else _CONTAINER_TAGS):
        tag = _short(node.tag.replace(_TAG, "!!"))
        raise Refused(key, f"YAML tag {tag} is not supported", node)
    if scalar and node.tag == _TAG + "int" and len(node.value) > MAX_DIGITS:
        raise Refused(key, f"a number of more than {MAX_DIGITS} digits", node)
    size = 1
    if not scalar:
        parents |= {id(node)}
        for sub, child in _children(node, key):
            size += _check(child, sub, depth + 1, parents, sizes)
            if size > MAX_NODES:
                raise Refused(key, f"holds more than {MAX_NODES:,} values", node)
    sizes[id(node)] = size
    return size


def _children(node: yaml.Node, key: str) -> list[tuple[str, yaml.Node]]:
    """(dotted key, node) of each item, every key of a mapping checked first."""
    if isinstance(node, yaml.SequenceNode):
        return [(f"{key}[{i}]", child) for i, child in enumerate(node.value)]
    children: dict[str, yaml.Node] = {}
    for name, child in node.value:
        if name.tag == _TAG + "merge":
            raise Refused(key, "merge keys (<<) are not supported: write the keys out", name)
        if not isinstance(name, yaml.ScalarNode):
            kind = "a list" if isinstance(name, yaml.SequenceNode) else "a mapping"
            raise Refused(key, f"keys must be names, got {kind}", name)
        if name.tag != _TAG + "str":
            raise Refused(key, f"keys must be names, got {_short(name.value)}", name)
        sub = f"{key}.{name.value}" if key else name.value
        if sub in children:
            raise Refused(sub, f"duplicate key {_short(name.value)}", name)
        children[sub] = child
    return list(children.items())


def _short(text: str, limit: int = 60) -> str:
    shown = repr(text)
    return shown if len(shown) <= limit else shown[: limit - 4] + "...'"


def _reason(error: BaseException) -> str:
    return getattr(error, "strerror", None) or str(error) or type(error).__name__
