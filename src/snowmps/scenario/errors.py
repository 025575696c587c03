"""The one error type of scenario files (a leaf: every scenario module may raise it)."""


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file, the field and what would be
    valid."""

    def __init__(self, message: str):
        # one line whatever a user's value holds (a newline in a string field is shown as \n)
        super().__init__(str(message).replace("\r", "\\r").replace("\n", "\\n"))
