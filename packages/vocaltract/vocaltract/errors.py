"""The package's exception root."""


class VocalTractError(Exception):
    """Root of every error raised by vocaltract."""


class ConfigError(VocalTractError):
    """A configuration or data file is missing, malformed or inconsistent."""


class DivergenceError(VocalTractError):
    """The integration produced a non-finite state or failed to converge."""
