"""The Session's robots: loaded once per arm, in a background thread, never under the session's lock."""

from __future__ import annotations

import dataclasses
import math
import threading

from robots.control import ExperimentConfig
from robots.loading import arm_key, load_arm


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
            return self._robots[name]
        if not self.background_load:
            self._robots[name] = self._load_one(cfg, name)
            return self._robots[name]
        if name in self._load_failed:
            raise RuntimeError(f"could not load robot {name!r}: {self._load_failed.pop(name)}")
        if name not in self._loading:
            th = threading.Thread(target=self._load, args=(cfg, name), name=f"lab-load-{key[-1]}", daemon=True)
            self._loading[name] = th
            th.start()
        return None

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

