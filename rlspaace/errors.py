"""Exceptions that the CLI turns into clean messages and exit codes."""


class UserError(Exception):
    """A problem with the user's input (file, value, missing artefact): exit code 2."""


class ScenarioError(UserError):
    """A scenario file that cannot be read or does not validate."""


class NetworkError(UserError):
    """Inconsistent network data: floating island, singular matrix, unknown bus."""


class DivergenceError(RuntimeError):
    """The simulation produced NaN or runaway values; the message names time and quantity."""


class Interrupted(Exception):
    """A run stopped by Ctrl-C or SIGTERM after keeping its finished work: exit code 130.

    The message says what was kept (e.g. the checkpoint written) and how to go on."""


class ClusterError(RuntimeError):
    """A Dask worker or scheduler failed during a run: exit code 3. The message says which
    work was lost and what was kept (e.g. the checkpoint written) and how to go on."""
