"""Messages of a known type whose body is not one message of it (cut short, longer, or another
type's on the channel): skipped by the log tools, counted per channel and told in one warning."""

MAX_NAMED = 5  # channels the warning names


class Malformed:
    def __init__(self, path):
        self.path = str(path)
        self.channels: dict[str, int] = {}

    def add(self, channel: str, n: int = 1) -> None:
        self.channels[channel] = self.channels.get(channel, 0) + n

    @property
    def count(self) -> int:
        return sum(self.channels.values())

    def warning(self, done: str = "skipped") -> str | None:
        if not self.channels:
            return None
        names = sorted(self.channels)
        shown = ", ".join(names[:MAX_NAMED]) + (", ..." if len(names) > MAX_NAMED else "")
        n = self.count
        return (
            f"warning: {self.path}: {n} message{'' if n == 1 else 's'} whose body is wrong for "
            f"its type (on {shown}); {done}"
        )
