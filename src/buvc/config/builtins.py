"""The built-in scenarios shipped in ``buvc/scenarios/``: their names, files and descriptions.

>>> "paper-1" in builtin_names() and builtin_path("paper-1").name
'paper-1.yaml'
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from buvc.config import checks as ck
from buvc.config.safe_yaml import load_text
from buvc.errors import ScenarioError

__all__ = ["builtin_description", "builtin_names", "builtin_path"]


def _scenario_dir() -> Traversable:
    return resources.files("buvc") / "scenarios"


def builtin_names() -> list[str]:
    """The names of the built-in scenarios, sorted (``buvc scenarios`` lists them)."""
    return sorted(p.name[:-5] for p in _scenario_dir().iterdir() if p.name.endswith(".yaml"))


def builtin_path(name: str) -> Path:
    """The YAML file of a built-in scenario.

    Raises
    ------
    ScenarioError
        If there is no built-in scenario of that name.
    """
    if name not in builtin_names():
        raise ScenarioError(
            f"unknown built-in scenario {name!r}{ck.suggest(name, builtin_names())}", key=None
        )
    return Path(str(_scenario_dir() / f"{name}.yaml"))


def builtin_description(name: str) -> str:
    """The ``description:`` line of a built-in scenario ("" if it has none)."""
    raw = load_text(builtin_path(name).read_text(encoding="utf-8"))
    return str(raw.get("description", "")) if isinstance(raw, dict) else ""
