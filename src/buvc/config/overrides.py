"""``--set key.path=value`` overrides of a scenario mapping, before it is validated.

Examples
--------
>>> apply_overrides({"cells": {"kind": "buvc"}}, ["cells.kind=voronoi", "stop.tolerance=1e-2"])
{'cells': {'kind': 'voronoi'}, 'stop': {'tolerance': 0.01}}
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Any

from buvc.config import checks as ck
from buvc.config.safe_yaml import parse_yaml
from buvc.errors import ScenarioError

__all__ = ["OVERRIDE", "apply_overrides", "apply_overrides_paths"]

OVERRIDE = "<override>"
"""The ``source`` of errors caused by a ``--set`` override."""
_OVERRIDE_KEY = re.compile(r"^[A-Za-z_][\w-]*(\[\d+\])*(\.[A-Za-z_][\w-]*(\[\d+\])*)*$")
_INDEX = re.compile(r"\[(\d+)\]")


def apply_overrides(raw: dict, overrides: list[str] | Mapping[str, Any] | None) -> dict:
    """A copy of ``raw`` with ``key.path=value`` overrides applied.

    Parameters
    ----------
    raw
        A scenario mapping (as read from YAML); not modified.
    overrides
        ``["cells.kind=voronoi", "robots.positions[0]=[1, 2]"]`` (each value
        parsed as YAML) or ``{"cells.kind": "voronoi"}`` (values used as given).
        Missing intermediate mappings are created; unknown keys are reported
        when the result is validated.

    Raises
    ------
    ScenarioError
        With ``source="<override>"`` for a malformed override.
    """
    return apply_overrides_paths(raw, overrides)[0]


def apply_overrides_paths(
    raw: dict, overrides: list[str] | Mapping[str, Any] | None
) -> tuple[dict, tuple[str, ...]]:
    """:func:`apply_overrides`, also returning the key paths that were set."""
    out = copy.deepcopy(raw)
    if not overrides:
        return out, ()
    items = overrides.items() if isinstance(overrides, Mapping) else map(_split_override, overrides)
    paths = []
    for key, value in items:
        if not isinstance(key, str) or not _OVERRIDE_KEY.match(key):
            raise ScenarioError(
                f"bad override key {key!r}: expected a dotted key path like "
                "'cells.kind' or 'robots.positions[0]'",
                source=OVERRIDE,
            )
        _set_path(out, key, value)
        paths.append(key)
    return out, tuple(paths)


def _split_override(text: str) -> tuple[str, Any]:
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(
            f"bad override {text!r}: expected KEY=VALUE, e.g. cells.kind=voronoi", source=OVERRIDE
        )
    key, _, value = text.partition("=")
    key = key.strip()
    if not value.strip():
        # YAML reads nothing as null, which would quietly mean "the default".
        raise ScenarioError(
            f"override {text!r} has no value: write {key}=null to ask for the default",
            source=OVERRIDE,
            key=key,
        )
    try:
        parsed, _ = parse_yaml(value, OVERRIDE)
    except ScenarioError as e:
        raise ScenarioError(
            f"cannot parse the value of {text!r}: {e.message}", source=OVERRIDE, key=key
        ) from None
    return key, parsed


def _set_path(raw: dict, key: str, value: Any) -> None:
    node: Any = raw
    steps: list[str | int] = []
    for part in key.split("."):
        name = part.split("[", 1)[0]
        steps += [name, *(int(i) for i in _INDEX.findall(part))]
    done = ""
    for step, nxt in zip(steps, [*steps[1:], None], strict=True):
        if isinstance(step, str):
            if not isinstance(node, dict):
                raise ScenarioError(
                    f"cannot set it: {done or 'the scenario'} is a "
                    f"{ck.type_name(node)}, not a mapping",
                    source=OVERRIDE,
                    key=key,
                )
            done = f"{done}.{step}" if done else step
        else:
            if not isinstance(node, list) or not -len(node) <= step < len(node):
                size = f"has {len(node)} items" if isinstance(node, list) else "is not a list"
                raise ScenarioError(f"no such item: {done} {size}", source=OVERRIDE, key=key)
            done = f"{done}[{step}]"
        if nxt is None:
            node[step] = value
        elif isinstance(step, str) and not isinstance(node.get(step), dict | list):
            node[step] = {} if isinstance(nxt, str) else node.get(step)
            node = node[step]
        else:
            node = node[step]
