"""Scenario files (TOML): schema, loading with clear errors, and building a runnable case."""

from .load import ScenarioError, load_scenario, scenario_path  # noqa: F401
