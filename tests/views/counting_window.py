"""A recording Meshcat window that counts the transforms sent to the nodes whose path holds a
word: how the live-view tests see how often a view moved its arm or marker."""

from __future__ import annotations

from typing import Any


def counting_window(word: str) -> Any:
    """A :class:`adaptkin.views.html_recording.RecordingWindow` whose ``moves`` counts the
    ``SetTransform`` commands to paths containing ``word`` (case-insensitive); needs meshcat."""
    from adaptkin.views.html_recording import RecordingWindow

    class CountingWindow(RecordingWindow):
        def __init__(self) -> None:
            super().__init__()
            self.moves = 0

        def send(self, command: Any) -> None:
            if type(command).__name__ == "SetTransform" and word in command.path.lower():
                self.moves += 1
            super().send(command)

    return CountingWindow()
