"""Exception hierarchy; the CLI maps each class to an exit status (README, Command line)."""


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
