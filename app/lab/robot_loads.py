"""The Session's robots: loaded once per arm, in a background thread, never under the session's lock.

The cache keeps the ``ROBOTS_KEPT`` arms used last (choice: 3, the arm in use and two to go back to
at once); an older one is dropped, and loaded again (~2.6 s, its meshes from the disk cache) if it
is chosen again. Every arm kept held its model, meshes and collision geometry: showing the 12
shipped arms in turn grew the lab's process by ~200 MB and kept it (benchmarks/bench_lab_abuse).
"""

from __future__ import annotations

import dataclasses
import math
import threading

from robots.control import ExperimentConfig
from robots.loading import arm_key, load_arm

ROBOTS_KEPT = 3  # loaded arms the session keeps (the one in use, and the ones used last)


class RobotLoads:
    """Mixin of :class:`app.lab.session.Session`: the robot cache and its background loads."""

    def _get_robot(self, cfg: ExperimentConfig):
        """The config's arm, or None while it loads in the background (RuntimeError if the load failed).

        A shipped arm by name comes from ``self.loader``; an arm of its own (``urdf``, ``ee_frame``,
        ``arm_joints``, ``locked``) from ``robots.loading.load_arm``.
        """
        key = arm_key(cfg)
        name = cfg.robot if key == (cfg.robot,) else key
        if name in self._robots:
            robot = self._robots.pop(name)
            self._robots[name] = robot  # the newest used, last (dicts keep their order)
            self._keep_recent()
            return robot
        if not self.background_load:
            self._robots[name] = self._load_one(cfg, name)
            self._keep_recent()
            return self._robots[name]
        if name in self._load_failed:
            raise RuntimeError(f"could not load robot {name!r}: {self._load_failed.pop(name)}")
        if name not in self._loading:
            th = threading.Thread(target=self._load, args=(cfg, name), name=f"lab-load-{key[-1]}", daemon=True)
            self._loading[name] = th
            th.start()
        return None

    def _keep_recent(self) -> None:
        """Drop the arms used longest ago beyond ROBOTS_KEPT (never the one the runs use)."""
        old = [k for k in list(self._robots) if self._robots.get(k) is not getattr(self, "robot", None)]
        dropped = old[:max(0, len(self._robots) - ROBOTS_KEPT)]  # the oldest first (dicts keep their order)
        for k in dropped:
            self._robots.pop(k, None)
        if dropped:
            from .memory import trim

            trim()  # (their meshes and geometry, once the last run that used them is gone)

    def _load_one(self, cfg: ExperimentConfig, name):
        return self.loader(name) if isinstance(name, str) else load_arm(dataclasses.replace(cfg, offline=self.offline))

    def _load(self, cfg: ExperimentConfig, name) -> None:
        try:
            self._robots[name] = self._load_one(cfg, name)
        except Exception as exc:  # noqa: BLE001 - a background thread's outermost boundary: logged, shown
            self._load_failed[name] = self.log.error("load", exc)
        finally:
            self._loading.pop(name, None)
            self._dirty_at = -math.inf  # retry the apply at the next frame

