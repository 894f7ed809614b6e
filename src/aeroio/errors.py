"""Typed errors. Every user-facing problem with input data is a :class:`LogError` whose message is
one line naming the file, the stream or field, the sample index (when there is one) and the problem.
The CLI prints that line and exits with code 2."""

from __future__ import annotations


class AeroioError(Exception):
    """Base class of every error aeroio raises on purpose (the CLI turns these into exit code 2)."""


class LogError(AeroioError, ValueError):
    """Bad flight-log input: ``<file>: <stream>[<index>]: <problem>``."""

    def __init__(
        self, problem: str, *, file: str | None = None, stream: str | None = None,
        index: int | None = None,
    ) -> None:
        self.problem = problem
        self.file = file
        self.stream = stream
        self.index = index
        super().__init__(self._message())

    def _message(self) -> str:
        where = self.stream or ""
        if self.index is not None:
            where += f"[{self.index}]"
        parts = [p for p in (self.file or "<memory>", where) if p]
        return ": ".join([*parts, self.problem]).replace("\n", " ")

    def at(self, file: str) -> LogError:
        """The same error, attributed to ``file`` (used by readers that build logs in memory)."""
        return LogError(self.problem, file=file, stream=self.stream, index=self.index)
