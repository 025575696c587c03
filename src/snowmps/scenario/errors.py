"""The one error type of scenario files (a leaf: every scenario module may raise it)."""


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file, the field and what would be
    valid."""
