"""Reading a config file (sweep and gaits configs alike) and checking its values.
The file is plain YAML data (name-keyed mappings, lists, numbers, text, true/false,
null): the file and then the node tree are checked first, so that no YAML shape ends
in a traceback, a hang or no memory.  A problem is a Refused naming the key; the
caller turns it into one ConfigError line naming the file too."""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from cpod.params import ParameterError, checked_float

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
_NAME = re.compile(r"^[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,99}$")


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
    return _parsed(_text(path))


def _text(path: Path) -> str:
    """A config file's text (a regular file, UTF-8, at most MAX_FILE_BYTES); Refused."""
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
        return raw.decode("utf-8")
    except FileNotFoundError:
        raise Refused("", "no such file") from None
    except UnicodeDecodeError as error:
        raise Refused("", f"cannot be read: not UTF-8 text ({error.reason})") from None
    except (OSError, ValueError) as error:
        raise Refused("", f"cannot be read: {_reason(error)}") from None


def _parsed(text: str) -> Any:
    """The plain data of a YAML text (None for an empty one), checked (_check); Refused."""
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


def read_sections(path: Path) -> dict:
    """A config file's mapping of sections; ConfigError for any problem with the file,
    its YAML, or a document that is empty or not a mapping."""
    try:
        data = read_yaml(path)
    except Refused as error:
        raise ConfigError(str(path), error.key, error.problem) from None
    if data is None:
        raise ConfigError(str(path), "", "is empty")
    if not isinstance(data, dict):
        raise ConfigError(
            str(path), "", f"must hold a mapping of sections, got {shown_value(data)}"
        )
    return data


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


class ConfigError(ValueError):
    """A config that cannot be run: ``str()`` is the one line to show the user."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        shown = key if len(key) <= 200 else key[:196] + "..."
        line = f"{source}: {shown}: {problem}" if key else f"{source}: {problem}"
        # control characters (a newline in a file name or a key) shown escaped
        escaped = (c if c.isprintable() else c.encode("unicode_escape").decode() for c in line)
        super().__init__("".join(escaped))


def join_key(key: str, sub: str | int) -> str:
    if isinstance(sub, int):
        return f"{key}[{sub}]"
    return f"{key}.{sub}" if key else sub


def shown_value(value: Any) -> str:
    if isinstance(value, dict | list):
        return f"a {'mapping' if isinstance(value, dict) else 'list'}"
    try:
        text = repr(value)
    except ValueError:  # an int of more digits than Python converts to text
        return "a number of thousands of digits"
    return text if len(text) <= 60 else text[:56] + "..."


def checked_mapping(
    key: str, value: Any, allowed: tuple, required: tuple = (), missing: str = "missing"
) -> dict:
    """``value`` if a mapping of ``allowed`` names holding the ``required`` ones."""
    if not isinstance(value, dict):
        raise Refused(key, f"must be a mapping, got {shown_value(value)}")
    for k in value:
        if not isinstance(k, str):
            raise Refused(key, f"keys must be names, got {shown_value(k)}")
        if k not in allowed:
            raise Refused(join_key(key, k), f"unknown key (expected one of {', '.join(allowed)})")
    for name in required:
        if name not in value:
            raise Refused(join_key(key, name), missing)
    return value


def checked_number(key: str, value: Any, positive: bool = False, **bound: Any) -> float:
    """``value`` as a finite float (> 0 if ``positive``; within ``bound``, checked_float's
    ``above``, ``at_least`` or ``inside``): cpod.params.checked_float, its problem a
    Refused."""
    if positive:
        bound["above"] = 0.0
    try:
        return checked_float(value, **bound, shown=shown_value)
    except ParameterError as error:
        raise Refused(key, str(error)) from None


def checked_whole(key: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int within [minimum, maximum]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise Refused(key, f"must be a whole number, got {shown_value(value)}")
    if value < minimum:
        raise Refused(key, f"must be >= {minimum}, got {shown_value(value)}")
    if maximum is not None and value > maximum:
        raise Refused(key, f"must be <= {maximum}, got {shown_value(value)}")
    return value


def checked_choice(key: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if one of ``choices``."""
    if value not in choices:
        raise Refused(key, f"must be one of {', '.join(choices)}, got {shown_value(value)}")
    return value


def checked_name(key: str, value: Any) -> str:
    """``value`` if a plain folder name: a config's name, its results folder's."""
    if not isinstance(value, str) or not _NAME.match(value):
        rule = "must be a plain folder name (up to 100 letters, digits and . _ + -)"
        raise Refused(key, f"{rule}, got {shown_value(value)}")
    return value
