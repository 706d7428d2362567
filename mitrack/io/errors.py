"""The error of bad user input, shared by every reader (importable from :mod:`mitrack.io.toml` too)."""


class InputError(ValueError):
    """Bad user input: a file, a field or a value. The CLI prints it and exits with 2."""
