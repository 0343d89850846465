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
