"""Named experiments: the paper's six robot × path cases, and six outside the paper's envelope.

A :class:`Scenario` is a plain set of :class:`~robots.config.ExperimentConfig` field values, used
the same way by the CLI (``--scenario NAME``, ``--scenario list``), the lab (a dropdown) and the
sweeps::

    cfg = scenario_config("fast", robot="rizon4", model="qp", task="soft", guard=True)

The paper's §5 paths are gentle: no joint comes within 0.5 rad of a limit, so eq. (27)'s band is
never entered. The six scenarios below leave that envelope; each summary says what it exercises,
and ``tests/test_scenarios.py`` checks it does (measured with ``qp`` at dt = 1e-3). They run at
the §5 preset otherwise (dt = 1e-4, α = 0.5, t_c = 0.01 s, δ = cos t + n̄(t)). Where a lag is
expected they raise ``abort_error`` to 0.5 m (the default 5 cm stop would end a soft-task run
that is lagging on purpose), and where the target must be caught up again they set k_p = 5 s⁻¹.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType

from .config import ExperimentConfig
from .paths import PAPER_PATHS
from .specs import PAPER_ROBOTS, ROBOTS, SPECS


@dataclass(frozen=True)
class Scenario:
    name: str
    summary: str
    values: Mapping[str, object]  # ExperimentConfig field values
    robots: tuple[str, ...]  # robots it can run on


def _scenario(name: str, summary: str, values: dict, robots: tuple[str, ...]) -> Scenario:
    return Scenario(name, summary, MappingProxyType(dict(values)), robots)


_PAPER = [
    _scenario(f"{robot}-{path}",
              f"the paper's §5 case: the {robot} follows the {path} path (one 10 s period) at the §5 preset",
              {"robot": robot, "path": path}, (robot,))
    for robot in PAPER_ROBOTS for path in PAPER_PATHS
]

# (the duplicate finder pairs these entries by shape: each is a declaration, data not logic)
_OUTSIDE = [
    _scenario(
        "fast",
        "velocity bounds bind: the five-petal path with a 3 s period (peak 0.67 m/s instead of 0.20 m/s). "
        "From t ≈ 0.9 s the hard task needs more than q̇_max = 0.65 rad/s (qp: infeasible); the soft task "
        "runs with some |q̇| at q̇_max, lags, and catches up by T (k_p = 5)",
        {"path": "five-petal", "period": 3.0, "duration": 3.0, "kp": 5.0, "abort_error": 0.5},
        ("panda", "rizon4", "ur5")),
    _scenario(
        "large",
        "eq. (27)'s band entered: the Lissajous path scaled 3× (0.36 m wide), period 12 s, first 6.5 s. "
        "A joint enters its smoothing band (Panda joint 2 at t ≈ 5.5 s, Rizon joint 4 at t ≈ 1.4 s) and "
        "the bounds there keep it inside its limits",
        {"path": "lissajous", "path_scale": 3.0, "period": 12.0, "duration": 6.5, "kp": 5.0,
         "abort_error": 0.5},
        ("panda", "rizon4")),
    _scenario(
        "near-limit",
        "start beside a limit: q₀ is the home pose with joint 6 0.05 rad above its lower limit, and the "
        "Lissajous path (10 s period, first 2.5 s) pushes it further towards it; eq. (27) stops it "
        "short of the limit (qp: Panda within 0.2 mrad, Rizon 40 mrad)",
        {"path": "lissajous", "period": 10.0, "duration": 2.5, "start_joint": 6, "start_side": "lower",
         "start_margin": 0.05},
        ("panda", "rizon4")),
    _scenario(
        "off-path",
        "a step in the target: w(0) = f(q₀) + 2 cm along z (heart path, 10 s period, first 1.5 s); "
        "with k_p = 5 the error decays from 2 cm to below 0.1 mm",
        {"path": "heart", "period": 10.0, "duration": 1.5, "target_offset": 0.02, "kp": 5.0},
        ("panda", "rizon4", "ur5")),
    _scenario(
        "out-of-reach",
        "reach exceeded and left: the reach path (ours) stretches straight out to 1.1 m from the base "
        "axis and back in 8 s, not refused up front (check_reach off). The hard task fails (qp: "
        "infeasible); the soft task lags by up to ~0.2 m at the far end and catches up on the way back",
        {"path": "reach", "reach_radius": 1.1, "period": 8.0, "duration": 8.0, "kp": 5.0, "abort_error": 0.5,
         "check_reach": False},
        ("panda", "rizon4", "ur5")),
    _scenario(
        "singular",
        "near a singular pose: the reach path out to 0.9 m from the base axis and back in 8 s, just "
        "inside the workspace; the arm almost stretches and σ_min(J) falls to ≈ 0.11 m/rad (40 % of "
        "its home value); qp still tracks",
        {"path": "reach", "reach_radius": 0.9, "period": 8.0, "duration": 8.0, "kp": 5.0, "abort_error": 0.5},
        ("panda", "rizon4")),
]

SCENARIOS: dict[str, Scenario] = {s.name: s for s in _PAPER + _OUTSIDE}
PAPER_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _PAPER)
OUTSIDE_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _OUTSIDE)

# Why a scenario cannot run on a robot (measured; where no reason is listed, a generic one is given).
_REFUSALS: dict[tuple[str, str], str] = {
    ("large", "ur5"): "the UR5's ±2π joint ranges put eq. (27)'s bands beyond ±5 rad, which a scaled "
                      "paper path does not reach",
    ("near-limit", "ur5"): "the UR5's joint 6 (wrist 3) turns tool0 about its own axis, so no path pushes "
                           "it towards its limit",
    ("singular", "ur5"): "0.9 m from the base axis is beyond the UR5's reach at its home height (it would "
                         "be out of reach, not near a singular pose)",
}


def get_scenario(name: str) -> Scenario:
    """The scenario ``name``; ValueError listing the valid names."""
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}") from None


def refusal(name: str, robot: str) -> str | None:
    """Why scenario ``name`` cannot run on ``robot`` (None if it can)."""
    sc = get_scenario(name)
    if robot in sc.robots:
        return None
    if (name, robot) in _REFUSALS:
        return _REFUSALS[(name, robot)]
    if name in PAPER_SCENARIOS:
        return f"it is the paper's case for the {sc.robots[0]}"
    joint = sc.values.get("start_joint", 0)
    n = SPECS[robot].n if robot in SPECS else None
    if n is not None and isinstance(joint, int) and joint > n:
        return f"it moves joint {joint}, and the {robot} has {n} joints"
    return "its values were chosen and checked for those robots only"


def scenario_config(name: str, **overrides) -> ExperimentConfig:
    """The validated ExperimentConfig of scenario ``name`` with ``overrides`` (any field) on top.

    Raises ValueError for an unknown scenario (listing the valid ones), an unknown field, a bad
    value, or a robot the scenario cannot run on (with the reason).
    """
    sc = get_scenario(name)
    known = {f.name for f in fields(ExperimentConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"unknown ExperimentConfig field(s) {unknown}; valid: {', '.join(sorted(known))}")
    cfg = ExperimentConfig(**{**sc.values, **overrides})
    why = refusal(name, cfg.robot) if cfg.robot in ROBOTS else None
    if why is not None:
        raise ValueError(f"scenario {name!r} cannot run on robot {cfg.robot!r}: {why}; "
                         f"it runs on {', '.join(sc.robots)}")
    return cfg.validate()


def describe() -> str:
    """One line per scenario: name, robots, summary (for ``--scenario list``)."""
    width = max(len(n) for n in SCENARIOS)
    return "\n".join(f"{s.name:{width}s}  [{', '.join(s.robots)}]  {s.summary}" for s in SCENARIOS.values())
