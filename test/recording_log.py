"""A logger for the fuzz tests' FaultLog: it keeps every line, so a test can read what a node
would have logged."""

from __future__ import annotations


class Log:
    """warning, error and info all append to :attr:`lines`."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)

    error = info = warning
