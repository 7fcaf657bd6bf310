"""The one exception type that flexbase raises for bad input."""


class FlexbaseError(ValueError):
    """Bad input: the message is one line that names the field and what is allowed."""
