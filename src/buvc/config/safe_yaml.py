r"""Safe YAML for files from anyone: limits checked while reading, a line for every key.

:func:`parse_yaml` reads YAML with PyYAML's safe constructors and refuses, before
anything is built, what would exhaust memory or the stack: alias bombs
(:data:`MAX_ALIAS_NODES`), aliases inside their own anchor, nesting deeper than
:data:`MAX_YAML_DEPTH` and integers longer than :data:`MAX_INT_DIGITS` digits.
It reads ``1e-3`` as a float (YAML 1.1 would read a string) and rejects duplicate
keys. Every problem is one :class:`~buvc.errors.ScenarioError` with the line.

Examples
--------
>>> data, lines = parse_yaml("a:\n  b: [1, 2e-3]\n", "s.yaml")
>>> data, lines["a.b[1]"]
({'a': {'b': [1, 0.002]}}, 2)
>>> parse_yaml("a: 1\na: 2\n", "s.yaml")
Traceback (most recent call last):
buvc.errors.ScenarioError: s.yaml: invalid YAML at line 2, column 1: duplicate key 'a'
"""

from __future__ import annotations

import re
from collections.abc import Hashable
from typing import Any

import yaml

from buvc.errors import ScenarioError

__all__ = ["MAX_ALIAS_NODES", "MAX_INT_DIGITS", "MAX_YAML_DEPTH", "load_text", "parse_yaml"]

MAX_YAML_DEPTH = 64
"""Deepest nesting of YAML lists and mappings accepted (a scenario needs about 6)."""
MAX_ALIAS_NODES = 1_000_000
"""Most values YAML aliases may add by repetition (guards against alias bombs)."""
MAX_INT_DIGITS = 30
"""Longest integer literal read from YAML (a seed fits in 20 digits)."""


try:  # libyaml's event parser is 5x faster; composing stays in Python (checked below)
    from yaml._yaml import CParser as _Parser

    def _init_parser(loader: object, stream: str) -> None:
        _Parser.__init__(loader, stream)
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    from yaml.parser import Parser as _Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _Parser(Reader, Scanner, _Parser):  # type: ignore[no-redef]
        pass

    def _init_parser(loader: object, stream: str) -> None:
        Reader.__init__(loader, stream)
        Scanner.__init__(loader)
        yaml.parser.Parser.__init__(loader)


class _Loader(
    yaml.composer.Composer, yaml.constructor.SafeConstructor, yaml.resolver.Resolver, _Parser
):
    """Safe YAML that reads ``1e-3`` as a float and rejects duplicate keys.

    It also refuses, while composing and before anything is built, nesting
    deeper than :data:`MAX_YAML_DEPTH`, an alias inside its own anchor and
    integers longer than :data:`MAX_INT_DIGITS` digits.
    """

    def __init__(self, stream: str) -> None:
        _init_parser(self, stream)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        yaml.composer.Composer.__init__(self)
        self._depth = 0
        self._open: list[str] = []

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) and event.anchor in self._open:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"the alias *{event.anchor} refers to a value that contains itself",
                event.start_mark,
            )
        if self._depth >= MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"lists and mappings nested more than {MAX_YAML_DEPTH} deep",
                event.start_mark,
            )
        anchor = getattr(event, "anchor", None) if not isinstance(event, yaml.AliasEvent) else None
        self._depth += 1
        if anchor is not None:
            self._open.append(anchor)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            if anchor is not None:
                self._open.pop()

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        digits = sum(ch.isdigit() for ch in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"an integer of {digits} digits (at most {MAX_INT_DIGITS})",
                node.start_mark,
            )
        return super().construct_yaml_int(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Hashable] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            if isinstance(key, Hashable):
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def parse_yaml(text: str, source: str) -> tuple[Any, dict[str, int]]:
    """Parse YAML text, returning the data and a ``key path -> line`` index."""
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is not None:
            _check_expansion(node)
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = " at line {}, column {}".format(*_place(text, mark)) if mark else ""
        problem = " ".join(str(e.problem or e.context or "syntax error").split())
        if "maximum nesting depth" in problem:  # libyaml >= 0.2.5 stops at 1000 levels itself
            problem = f"lists and mappings nested more than {MAX_YAML_DEPTH} deep"
        raise ScenarioError(f"invalid YAML{where}: {problem}", source=source) from None
    except yaml.reader.ReaderError as e:
        line = text.count("\n", 0, max(e.position, 0)) + 1
        char = e.character if isinstance(e.character, int) else ord(str(e.character)[:1] or " ")
        raise ScenarioError(
            f"invalid YAML at line {line}: unacceptable character #x{char:04x} "
            "(only printable text is allowed)",
            source=source,
        ) from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"invalid YAML: {' '.join(str(e).split())}", source=source) from None
    finally:
        if loader is not None:
            loader.dispose()
    lines: dict[str, int] = {}
    _index_lines(node, lines)
    return data, lines


def _place(text: str, mark: yaml.Mark) -> tuple[int, int]:
    """A mark's 1-based line and column, clamped to the text (libyaml marks end of input
    one line past the last)."""
    rows = text.split("\n")
    if text.endswith("\n"):
        rows.pop()
    if mark.line < len(rows) or not rows:
        return mark.line + 1, mark.column + 1
    return len(rows), len(rows[-1]) + 1


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for kv in node.value for n in kv]
    return list(node.value) if isinstance(node, yaml.SequenceNode) else []


def _check_expansion(root: yaml.Node) -> None:
    """Refuse YAML whose aliases repeat more than :data:`MAX_ALIAS_NODES` values.

    Counts the values of the expanded document without expanding it (each
    distinct node once, bottom-up), so a few hundred bytes of nested aliases
    are refused at once instead of exhausting memory when read.
    """
    size: dict[int, int] = {}
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in size:
            continue
        kids = _children(node)
        if done:
            size[id(node)] = 1 + sum(size[id(k)] for k in kids)
        else:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in size)
    if size[id(root)] - len(size) > MAX_ALIAS_NODES:
        raise yaml.composer.ComposerError(
            None,
            None,
            f"aliases expand the document to {size[id(root)]:.3g} values (at most "
            f"{MAX_ALIAS_NODES:.0e} repeated values are allowed)",
            root.start_mark,
        )


def _index_lines(root: yaml.Node | None, out: dict[str, int]) -> None:
    """Record the line of every key path, visiting each (possibly aliased) node once."""
    seen: set[int] = set()
    stack = [(root, "")]
    while stack:
        node, path = stack.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode):
                    p = f"{path}.{k.value}" if path else str(k.value)
                    out.setdefault(p, k.start_mark.line + 1)
                    stack.append((v, p))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out.setdefault(f"{path}[{i}]", v.start_mark.line + 1)
                stack.append((v, f"{path}[{i}]"))


def load_text(text: str) -> Any:
    """The data of a trusted YAML text (a built-in file), read with the same rules."""
    return yaml.load(text, Loader=_Loader)
