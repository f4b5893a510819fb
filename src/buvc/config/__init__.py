"""Scenarios: the frozen settings, their YAML loading and validation, maps and overrides."""

__all__: list[str] = []
