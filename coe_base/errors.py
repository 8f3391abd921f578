"""The error types the CLI turns into one line: bad user input (exit status 2) and a file that could not
be written (exit status 3)."""


class ConfigError(ValueError):
    """A value given by the user is not allowed; the message names the value and what is allowed."""


class WriteError(OSError):
    """A file could not be written: the disk is full, over quota, read-only or failing, or permission is
    denied. The message says what could not be written, where, what was kept and what to do."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()
