"""YAML as a config may be: safe tags only, no duplicate keys, bounded nesting and alias expansion.

PyYAML's ``SafeLoader`` constructs no objects, but a small document can still nest without bound
or expand through aliases to billions of nodes ("billion laughs"); both are refused before
anything is constructed. Every refusal is a one-line ``ConfigError`` naming the source, line and
column.
"""

import collections.abc
import os

import yaml

from evoes.util import bounded_reads

#: The most nodes a YAML document may expand to through its aliases (a plain config has hundreds;
#: a 1 kB "billion laughs" of nested aliases, billions), and the deepest nesting it may have.
YAML_NODES = 1_000_000
YAML_DEPTH = 64


class ConfigError(ValueError):
    """A config that cannot describe a run; the message names the file, the key and the fix."""


class _Refused(yaml.MarkedYAMLError):
    """YAML that parses but that a config may not be: a duplicate key, too deep, too large."""


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicate keys, nesting deeper than ``YAML_DEPTH`` and
    documents whose aliases expand past ``YAML_NODES`` nodes, all before anything is constructed."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > YAML_DEPTH:
                raise _Refused(
                    problem=f"nested more than {YAML_DEPTH} levels deep", problem_mark=self.peek_event().start_mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_document(self):
        node = super().compose_document()
        _expanded_size(node)
        return node

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # merged keys may be overridden: that is what merging is for
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, collections.abc.Hashable):
                if key in seen:
                    raise _Refused(problem=f"the key {key!r} is given twice", problem_mark=key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


def _expanded_size(root) -> int:
    """The number of nodes ``root`` stands for with every alias expanded, counted once per
    distinct node (without recursion); refuses more than ``YAML_NODES`` and recursive aliases."""
    sizes, open_nodes, stack = {}, set(), [(root, False)]
    while stack:
        node, children_done = stack.pop()
        children = (
            [c for pair in node.value for c in pair]
            if isinstance(node, yaml.MappingNode)
            else (node.value if isinstance(node, yaml.SequenceNode) else [])
        )
        if children_done:
            open_nodes.discard(id(node))
            sizes[id(node)] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[id(node)] > YAML_NODES:
                raise _Refused(
                    problem=f"its aliases expand to more than {YAML_NODES:,} values (an alias bomb?)",
                    problem_mark=node.start_mark,
                )
            continue
        if id(node) in sizes:
            continue
        if id(node) in open_nodes:
            raise _Refused(problem="an alias refers to a node that contains it", problem_mark=node.start_mark)
        open_nodes.add(id(node))
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def load_yaml(text: str, source: str):
    """The YAML document ``text``, safely (see ``_Loader``); errors as one-line ``ConfigError``
    naming ``source``, the line and the column."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (_Loader is a SafeLoader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        if isinstance(error, _Refused):
            raise ConfigError(f"{source}: {problem}{where}") from None
        raise ConfigError(f"{source} is not valid YAML: {problem}{where}") from None


def read_yaml(path: str | os.PathLike):
    """The YAML document in the text file ``path``; a directory, a binary or non-UTF-8 file, one
    over ``bounded_reads.CONFIG_BYTES`` or an unreadable one is a ``ConfigError`` naming it."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ConfigError(f"{path} is a directory, not a config file (a YAML file)")
    try:
        blob = bounded_reads.read_bytes(path, bounded_reads.CONFIG_BYTES, "a config")
    except bounded_reads.TooLarge as error:
        raise ConfigError(str(error)) from None
    except FileNotFoundError:
        raise ConfigError(f"no config file at {path}") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read it ({error.strerror})") from None
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if text is None or "\0" in text:
        raise ConfigError(f"{path} is not a text file: a config is YAML text (UTF-8)")
    return load_yaml(text, path)
