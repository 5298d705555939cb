"""The one exception type the capture stage raises."""


class CaptureError(ValueError):
    """A photo, board or ring could not be measured; the message is one line naming the file."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
