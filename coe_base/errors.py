"""One error type for bad user input: the CLI prints it on one line and exits with status 2."""


class ConfigError(ValueError):
    """A value given by the user is not allowed; the message names the value and what is allowed."""
