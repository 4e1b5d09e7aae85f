"""A stepping process that grew beyond the limit is replaced before the runs restart (Session._recycle_remote)."""

from __future__ import annotations

from app.lab.session import Session
from robots.control import ExperimentConfig


class FakeRemote:
    def __init__(self, growth: int):
        self.growth, self.closed, self.replacement = growth, False, None
        self.calls: list[tuple] = []

    def warm(self, cfg, models):
        self.calls.append(("warm", tuple(models)))

    def setup(self, exps):
        self.calls.append(("setup", len(exps)))

    def reset(self, exps, which):
        self.calls.append(("reset", tuple(which)))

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
    s._upload_running = ("x.py", "", big)  # not while an upload is being checked there
    s._recycle_remote()
    assert s.remote is big
    s._upload_running = None
    s.check_upload("x.py", "")  # one only queued: checked in the new process
    s._recycle_remote()
    assert big.closed and s.remote is big.replacement and s.recycled == 1
    s.stepper_growth_limit = 0  # 0: never
    s.remote = FakeRemote(10 ** 12)
    s._recycle_remote()
    assert s.recycled == 1


def test_a_refused_setting_leaves_the_stepping_process_and_its_runs_as_they_were(monkeypatch):
    # bench_lab_abuse: the process was replaced before a setting the experiment then refused, so the new
    # child had no runs, the next Reset failed there (IndexError) and the lab stepped in its own process
    # from then on. The new runs are now built first; only then is a grown process replaced.
    import app.lab.session as session_module

    s = Session(lambda: (ExperimentConfig(model="qp", duration=0.05), ["qp"]), background_load=False)
    assert s.apply_settings() and len(s.runs) == 1
    big = FakeRemote(s.stepper_growth_limit + 1)
    s.remote = big

    def refused(*_a, **_k):
        raise ValueError("a setting the experiment refuses")

    real = session_module.Experiment
    monkeypatch.setattr(session_module, "Experiment", refused)
    assert not s.apply_settings(force=True) and "Not applied" in s.warning
    assert s.remote is big and not big.closed and s.recycled == 0 and big.calls == []
    monkeypatch.setattr(session_module, "Experiment", real)
    assert s.apply_settings(force=True)  # accepted: replaced, then warmed and set up with the new runs
    new = big.replacement
    assert big.closed and s.remote is new and s.recycled == 1
    assert new.calls == [("warm", ("qp",)), ("setup", 1)], new.calls


def test_the_session_keeps_the_arms_used_last_and_lets_older_ones_go():
    # bench_lab_abuse: the 12 shipped arms shown in turn stayed loaded (~200 MB); the per-robot caches
    # (collision geometry, capsules, link meshes) held them too, as lru_cache keys
    import gc
    import weakref

    from app.lab.robot_loads import ROBOTS_KEPT
    from robots.robot import per_robot

    class Arm:  # a Robot stand-in: identity-hashed, weak-referenceable
        pass

    loads: list[str] = []

    def loader(name):
        loads.append(name)
        return Arm()

    s = Session(lambda: (ExperimentConfig(model="qp"), ["qp"]), background_load=False, loader=loader)
    seen = per_robot(lambda robot: object())
    refs = []
    for name in ("panda", "rizon4", "ur5", "ur10", "kinova"):
        arm = s._get_robot(ExperimentConfig(robot=name))
        seen(arm)
        refs.append(weakref.ref(arm))
        del arm
    assert list(s._robots) == ["ur5", "ur10", "kinova"] and len(s._robots) == ROBOTS_KEPT
    gc.collect()
    assert [r() is None for r in refs] == [True, True, False, False, False]  # the per-robot cache let go too
    s._get_robot(ExperimentConfig(robot="ur5"))  # used again: the newest, nothing loaded
    assert list(s._robots) == ["ur10", "kinova", "ur5"] and loads.count("ur5") == 1
    s._get_robot(ExperimentConfig(robot="panda"))  # dropped before: loaded again
    assert loads.count("panda") == 2 and list(s._robots) == ["kinova", "ur5", "panda"]
