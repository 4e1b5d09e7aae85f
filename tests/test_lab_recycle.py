"""A stepping process that grew beyond the limit is replaced before the runs restart (Session._recycle_remote)."""

from __future__ import annotations

from app.lab.session import Session
from robots.control import ExperimentConfig


class FakeRemote:
    def __init__(self, growth: int):
        self.growth, self.closed, self.replacement = growth, False, None

    def fresh(self):
        self.closed = True
        self.replacement = FakeRemote(0)
        return self.replacement


def test_a_grown_stepping_process_is_replaced_and_a_small_one_kept():
    s = Session(lambda: (ExperimentConfig(model="qp"), ["qp"]), background_load=False)
    small = FakeRemote(10_000_000)
    s.remote = small
    s._recycle_remote()
    assert s.remote is small and s.recycled == 0
    big = FakeRemote(s.stepper_growth_limit + 1)
    s.remote = big
    s.check_upload("x.py", "")  # not while an upload is (to be) checked there
    s._recycle_remote()
    assert s.remote is big
    s._upload_wanted = None
    s._recycle_remote()
    assert big.closed and s.remote is big.replacement and s.recycled == 1
    s.stepper_growth_limit = 0  # 0: never
    s.remote = FakeRemote(10 ** 12)
    s._recycle_remote()
    assert s.recycled == 1
