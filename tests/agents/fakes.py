"""Fakes shared by the agents' flight tests: a sim clock the tests move by hand."""


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now_s(self) -> float:
        return self.t
