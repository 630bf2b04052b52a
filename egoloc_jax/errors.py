"""The error shape of bad input: it names the file and the field at fault."""

from __future__ import annotations

__all__ = ["FileFieldError"]


class FileFieldError(ValueError):
    """Bad input in a file: `file`, the `field` at fault (or None), and the `message`."""

    def __init__(self, file: str, field: str | None, message: str) -> None:
        self.file = str(file)
        self.field = field
        self.message = message
        where = f"{self.file}: {field}" if field else self.file
        super().__init__(f"{where}: {message}")
