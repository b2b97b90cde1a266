"""Exception hierarchy; the CLI maps each class to an exit status (README, Command line)."""

import reprlib

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother = 2, 4, 4, 40, 40


def short_repr(value, limit=60):
    """repr of a value for a one-line message, bounded however large or nested the value is
    (a YAML alias bomb is a tiny file whose full repr runs to gigabytes)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class PipelineError(Exception):
    """Base class: a failure with a one-line message that says what to do."""

    exit_code = 1


class ConfigError(PipelineError):
    """A config key is unknown, mistyped or out of range (exit 2)."""

    exit_code = 2


class InputError(PipelineError):
    """A file, image or measurement cannot be used as given (exit 2)."""

    exit_code = 2


class ConvergenceError(PipelineError):
    """An adjustment did not converge or its geometry is too weak to solve (exit 1)."""

    exit_code = 1
