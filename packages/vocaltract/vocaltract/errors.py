"""The package's exception root."""


class VocalTractError(Exception):
    """Root of every error raised by vocaltract."""


class ConfigError(VocalTractError):
    """A configuration or data file is missing, malformed or inconsistent."""


class DivergenceError(VocalTractError):
    """The integration produced a non-finite state or failed to converge."""


class TrajectoryError(ConfigError):
    """A command trajectory file is missing or malformed (see
    :mod:`vocaltract.control.trajectory`).

    Attributes
    ----------
    path : str
        The file (or the source label of an in-memory description).
    entry : str
        The offending entry, e.g. ``segments[2].commands.jaw_rotation.frequency_hz``; empty
        when the file as a whole is at fault (missing, not YAML).
    problem : str
        What is wrong with it.
    """

    def __init__(self, path, entry, problem):
        self.path, self.entry, self.problem = str(path), entry, problem
        where = f'{self.path}: {entry}' if entry else self.path
        super().__init__(f'{where}: {problem}')


class RecordingError(ConfigError):
    """A recording, its sensor map, palate trace or registration file is missing or malformed
    (see :mod:`vocaltract.io.recordings`).

    Attributes
    ----------
    path : str
        The file.
    sample : int or None
        The offending sample (0-based; for a text file, the data row), None when the file as a
        whole is at fault.
    field : str
        The offending field (column, channel and coordinate, map entry), empty if none.
    problem : str
        What is wrong with it.
    """

    def __init__(self, path, problem, sample=None, field=""):
        self.path, self.sample, self.field, self.problem = str(path), sample, field, problem
        where = [self.path]
        if sample is not None:
            where.append(f"sample {sample}")
        if field:
            where.append(f"field {field}")
        super().__init__(f"{': '.join(where)}: {problem}")
