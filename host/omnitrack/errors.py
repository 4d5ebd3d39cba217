"""The one exception type that reaches the user as a single `error: ...` line."""


class UserError(Exception):
    """Bad input or a failed run; the message names the cause. Exit status 2 by default."""

    def __init__(self, message: str, status: int = 2):
        super().__init__(message)
        self.status = status
