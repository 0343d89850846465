"""Errors a user can act on: each names the file (or input) and the problem in one line."""

from __future__ import annotations


class InputError(ValueError):
    """Malformed or unusable input. The CLI prints it as one line and exits with code 2."""

    def __init__(self, source: object, problem: str):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")

    def __reduce__(self):  # picklable, so that it crosses from a Dask worker unchanged
        return (InputError, (self.source, self.problem))


class DeviceError(InputError):
    """A device that failed (a laser or a servo board): one line naming its port. Every driver
    raises it (or a subclass); every caller that rides out a fault catches it."""

    def __reduce__(self):
        return (type(self), (self.source, self.problem))


class DeviceGone(DeviceError):
    """A device that stayed away longer than the command's patience (``--device-timeout``):
    the command ends with exit code 3. ``partial``: what was recorded before (a sweep of the
    scans taken), for the command to keep; ``None`` where nothing was."""

    def __init__(self, source: object, problem: str, partial=None):
        super().__init__(source, problem)
        self.partial = partial

    def __reduce__(self):
        return (DeviceGone, (self.source, self.problem))
