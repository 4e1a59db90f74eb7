"""Exception hierarchy. Every user-facing error is an AvcError (a ValueError);
the CLI prints it as one line on stderr and exits with status 2."""


class AvcError(ValueError):
    """Base class for errors caused by bad user input."""


class ScenarioError(AvcError):
    """A scenario value is missing, of the wrong type or out of range."""


class InputError(AvcError):
    """A command-line or API argument is invalid (unknown concept, empty band, ...)."""


class StabilityError(AvcError):
    """A requested step size or setting cannot converge."""
