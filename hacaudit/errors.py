"""The errors hacaudit raises on purpose. The command layer maps each to one line and an exit code."""


class HacauditError(Exception):
    """Base class of every error hacaudit raises on purpose."""


class ConfigError(HacauditError, ValueError):
    """An impossible or unknown configuration value, env id or teacher."""


class LogError(HacauditError):
    """A log that cannot be read: missing, not MCAP, another tool's, or an unknown schema."""


class OutputExistsError(HacauditError):
    """An output path exists and overwriting was not asked for.

    ``replaceable`` says whether asking to overwrite would replace it (not so for a
    folder where a file is to go); the command layer then says how to ask.
    """

    def __init__(self, message: str, replaceable: bool = True) -> None:
        super().__init__(message)
        self.replaceable = replaceable


class NonFiniteError(HacauditError):
    """A NaN or infinite observation, reward or loss stopped training."""


class RecordingError(HacauditError, OSError):
    """An output (log, checkpoint, resume state) could not be written: disk full, no permission.

    What was written before the failure is kept and finished as far as the disk allows.
    """


class CheckpointError(HacauditError):
    """A file that is not a hacaudit checkpoint, or one of an unknown version.

    Defined here, not in :mod:`hacaudit.persist.checkpoint`, so that the command layer can map
    it to an exit code without importing torch.
    """

