"""Exceptions shared by every package."""


class ConfigurationError(ValueError):
    """A configuration file or parameter is unusable; the message says which and why."""
