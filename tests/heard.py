"""An observer for tests: the names of the executed phases and the events, in order."""

from twin.cell.observer import CycleObserverBase


class Heard(CycleObserverBase):
    """The executed phases' names and the event lines a cycle told its observers."""

    def __init__(self) -> None:
        self.phases: list[str] = []
        self.events: list[str] = []

    def on_executed(self, phase, planned, report) -> None:
        self.phases.append(phase)

    def on_event(self, text: str) -> None:
        self.events.append(text)
