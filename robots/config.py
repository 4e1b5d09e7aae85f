"""ExperimentConfig: the ONE home of every parameter of a §5 experiment (robot × path × model).

The headless CLI, the browser lab and the sweeps generate their flags and controls from its fields
and their metadata (``_f``). Where the paper is silent, the field's help says what we chose; the
fields marked ``ours=True`` are NOT in the paper (additions of ours, off / neutral by default):

  task, task_weight    the soft task (robots.kinematic_qp): a slack s on J q̇ = ẇ, weight μ/2‖s‖²
  guard                the command guard (robots.guard): the applied q̇ saturated to eq. (27)'s bounds
  path_scale, reach_radius, target_offset, start_joint/start_side/start_margin, check_reach
                       the knobs of the scenarios outside the paper's envelope (robots.scenarios)
  euler_clamp          solvers.params
  track, obstacles, safety_distance, obstacle_gain, accel_max
                       the tasks and limits beyond eq. (26)–(27) (robots.tasks, docs/TASKS.md)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import solvers
from solvers import INTEGRATORS, MODELS, NOISE_KINDS, ModelParams

from .kinematic_qp import LIMIT_CENTERS, TASKS, TRACKS
from .obstacles import check_base_clear, parse_obstacles
from .paths import PATHS
from .specs import ROBOTS, SPECS

JOINT_LIMIT_PRESETS = ("robot", "paper")
PLANTS = ("kinematic", "mujoco")  # what the command drives (robots.plant; mujoco: ours)
# fields of ours that to_dict leaves out while they hold their default (a sweep row's config hash from
# before they existed is unchanged)
_OMIT_AT_DEFAULT = {"track": "position", "obstacles": None, "safety_distance": 0.02, "plant": "kinematic",
                    "obstacle_gain": 5.0, "accel_max": None,
                    "physics_substeps": 1, "servo_frequency": 20.0, "scene_obstacles": None}
PROBLEMS = ("robot", "eq25")  # the ``problem`` field: a §5 robot experiment, or §4's eq. (25)
# the MuJoCo timestep h = dt / physics_substeps must lie in this range [s] (robots.plant, docs/PHYSICS.md)
PHYSICS_TIMESTEP_RANGE = (1e-6, 5e-3)
PHYSICS_SUBSTEPS_MAX = 1000
SEED_MAX = 2**32 - 1  # the white-noise seed's range [0, SEED_MAX] (32 bits: exact in a float field, an int64 column)


def is_waypoint_file(path) -> bool:
    """A ``path`` value that names a waypoint file (robots.waypoints) rather than a built-in path."""
    return isinstance(path, str) and path.lower().endswith(".csv")
# Paper §5.1's joint-angle range (degrees), "consistent with ... the real robot arm" (the Rizon's).
PAPER_Q_LOWER_DEG = (-161.0, -131.5, -172.5, -107.0, -172.5, -82.5, -172.5)
PAPER_Q_UPPER_DEG = (161.0, 131.5, 172.5, 155.0, 172.5, 262.5, 172.5)



class LiveModels:
    """The ``model`` field's choices: the live registry (plugins included, ``solvers.models.register``),
    plus the composed names BASE/ACTIVATION (``solvers.networks.compose``) on first use."""

    def __iter__(self):
        return iter(tuple(MODELS))

    def __len__(self) -> int:
        return len(MODELS)

    def __contains__(self, name) -> bool:
        if name in MODELS:
            return True
        try:
            solvers.get_spec(name)
        except (ValueError, TypeError):
            return False
        return True

    def __repr__(self) -> str:
        return repr(tuple(MODELS))


def _float_or_urdf(text: str) -> float | str:
    """qdot_max from text: a number, or ``urdf`` (each joint's URDF velocity limit)."""
    return "urdf" if text.strip().lower() == "urdf" else float(text)


def _f(default, help: str, choices=None, *, label: str | None = None, lo: float | None = None,
       hi: float | None = None, step: float | None = None, lab: bool = False, ours: bool = False,
       group: str = "Parameters", cli: bool = True, ours_choices: tuple = (), open_choices: bool = False,
       parse=None, multi: bool = False, number_field: bool = False, **kw):
    """A field with its metadata, the one home of everything a control or a flag needs.

    help: the flag's help and the control's hint; choices: the valid values (a dropdown);
    label: the control's label (lab=True: the field has a lab control); lo/hi/step: its range;
    ours: NOT in the paper (the lab labels it "(ours)"); group: the lab folder it sits in;
    cli: False → no flag of its own (``model_args``: set through ``--set NAME=VALUE``);
    ours_choices: the choices that are ours (the lab labels those options "(ours)" instead);
    open_choices: other values are valid too (path: a waypoint file); parse: text → value (the CLI,
    sweeps); multi: the flag takes several values, joined by commas (``--locked a=0 b=1``);
    number_field: the control is a number field even where lo and hi are both set (not a slider).
    """
    md: dict = {"help": help, "lab": lab, "ours": ours, "group": group, "cli": cli, "open_choices": open_choices,
                "multi": multi, "number_field": number_field}
    if ours_choices:
        md["ours_choices"] = tuple(ours_choices)
    if parse is not None:
        md["parse"] = parse
    if choices is not None:
        md["choices"] = choices if isinstance(choices, LiveModels) else tuple(choices)
    for key, val in (("label", label), ("lo", lo), ("hi", hi), ("step", step)):
        if val is not None:
            md[key] = val
    return field(default=default, metadata=md, **kw)


@dataclass
class ExperimentConfig:
    """Every parameter of one §5 experiment (robot × path × model)."""

    robot: str = _f("panda", "robot model (--robot list: every shipped arm with its DOF, joints, end "
                    "effector and URDF)", ROBOTS, label="Robot", lab=True, group="Experiment")
    path: str = _f("heart", "end-effector path (eq. 28–30; reach: ours), or a waypoint file FILE.csv "
                   "(columns x,y,z or t,x,y,z [m, s]; a periodic cubic spline, robots.waypoints; ours)", PATHS,
                   label="Path", lab=True, group="Experiment", open_choices=True)
    model: str = _f("sptc-an-foznn", "neural model (or qp: exact QP by quadprog each step); plugins with "
                    "--plugin (docs/MODELS.md)", LiveModels(), label="Model", lab=True, group="Experiment")
    activation: str | None = _f(None, "with model znn or gnn: another activation Φ of solvers.activations "
                                "(e.g. sign-bi-power; its parameters with --set r=0.5); none → the model's own")
    model_args: tuple[tuple[str, float], ...] = _f((), "the network's own declared parameters as (name, value) "
                                                   "pairs (--set NAME=VALUE; solvers.network.Param)", cli=False)
    duration: float = _f(10.0, "total time [s] of the run (paper: one 10 s path period; a shorter run is the "
                         "first seconds of the same path)", label="Duration [s]", lo=1e-6, step=0.5, lab=True)
    period: float = _f(10.0, "path period T [s] (paper: 10 s), whatever the duration: a faster or slower path "
                       "is asked for here", label="Path period [s]", lo=1e-3, step=0.5, lab=True)
    dt: float = _f(1e-4, "forward-Euler step [s] (paper silent for §5; we use 1e-4: the literal "
                   "SPTC-AN-FOZNN diverges after t_c = 0.01 s for dt ≥ 5e-4 (REPRODUCTION.md); §4 uses 1e-3)",
                   label="dt [s]", lo=1e-9, step=1e-5, lab=True)
    integrator: str = _f("euler", "time integrator of (q, y): euler = the paper's forward Euler; rk4, "
                         "taylor-zhang: ours (solvers.integrators; rk45 is §4-only)", tuple(INTEGRATORS),
                         label="Integrator", lab=True, ours=True,
                         ours_choices=tuple(k for k, v in INTEGRATORS.items() if v.ours))
    alpha: float = _f(0.5, "fractional order α (§5: 0.5)", label="α", lo=0.05, hi=1.0, step=0.05, lab=True)
    t_c: float = _f(0.01, "predefined convergence time t_c [s] (§5: 0.01)", label="t_c [s]", lo=1e-9,
                      step=1e-4, lab=True)
    gamma: float = _f(2.0, "gain γ (§4: 2; §5 silent)", label="γ", lo=1e-12, step=0.1, lab=True)
    zeta: float | None = _f(None, "ζ of the anti-noise models; none → the rule ζ = 5Δ (§4)", label="ζ",
                              lo=0.0, step=0.1, lab=True)
    euler_clamp: bool = _f(False, "NOT the paper: overshoot-free Euler step of the ZNN activations "
                           "(solvers.params, euler_clamp); false = the literal model. Applies to the "
                           "zeroing-type models only; ignored for the gradient-type models and qp",
                           label="Euler clamp", lab=True, ours=True)
    noise: str = _f("cos+white", "noise δ(t) kind (§5: cos t + n̄(t))", NOISE_KINDS, label="Noise", lab=True)
    noise_amplitude: float = _f(1.0, "noise amplitude (§5: 1 → δ = cos t + n̄(t), Δ = 2)",
                                  label="Noise amplitude", lo=0.0, step=0.1, lab=True)
    seed: int = _f(0, "seed of the white noise, an integer in [0, 2**32 - 1]", label="Seed", lo=0, hi=SEED_MAX,
                   step=1, lab=True, number_field=True)
    iota: float = _f(1.0, "ι of ρ = ι(q − q₀) (§5: 1)")
    qdot_max: float | str = _f(0.65, "joint-velocity bound q̇± = ±qdot_max [rad/s] (§5: 0.65), or urdf = "
                               "each joint's <limit velocity> (ours)", parse=_float_or_urdf)
    kappa1: float = _f(0.8, "κ₁ ∈ (0,1) of eq. (27), lower-limit smoothing (paper silent; we use 0.8)")
    kappa2: float = _f(0.8, "κ₂ ∈ (0,1) of eq. (27), upper-limit smoothing (paper silent; we use 0.8)")
    limit_center: str = _f("paper", "centre of eq. (27)'s κ: paper = 0 where q⁻<0<q⁺ else midpoint; "
                           "midpoint = always the range's midpoint", LIMIT_CENTERS)
    joint_limits: str = _f("robot", "joint limits: the robot's own, or paper = §5.1's list", JOINT_LIMIT_PRESETS)
    heart_scale: float = _f(0.025, "heart scale a of eq. (28) [m] (paper silent; we use 0.025)")
    kp: float = _f(0.0, "position feedback b = ẇ + kp(w − f(q)) [1/s] (0 = paper)", label="k_p", lab=True, ours=True)
    singular_threshold: float = _f(1e-3, "stop as singular when σ_min(J) falls below this [m/rad]")
    abort_error: float = _f(0.05, "stop as diverged when the tracking error exceeds this [m]")
    limit_tolerance: float = _f(1e-9, "a joint beyond its limit by more than this [rad] counts as a violation")
    stop_on_limit: bool = _f(False, "stop at the first joint-limit violation (else report it at the end)")
    offline: bool | None = _f(None, "robot loading: offline only (none → env TVQP_OFFLINE)")
    # --- beyond the paper (ours; the defaults are the paper's literal setting) -------------------
    task: str = _f("hard", "end-effector task: hard = eq. (26) J q̇ = ẇ (the paper); soft = J q̇ − s = ẇ "
                   "with (μ/2)‖s‖² in the cost, always feasible (ours)", TASKS, label="Task", lab=True,
                   ours=True, group="Beyond the paper")
    task_weight: float = _f(1e4, "μ > 0 of the soft task's (μ/2)‖s‖² (ours; larger tracks closer, "
                            "REPRODUCTION.md)", label="Task weight μ", lo=1e-3, hi=1e9, lab=True, ours=True,
                            group="Beyond the paper")
    guard: bool = _f(False, "command guard (ours): the applied q̇ is saturated to eq. (27)'s bounds "
                     "d⁻(q) ≤ q̇ ≤ d⁺(q) before the Euler update of q; the network's state is untouched",
                     label="Command guard", lab=True, ours=True, group="Beyond the paper")
    path_scale: float = _f(1.0, "scale c of the path's shape about its start point (ours; 1 = the paper)",
                           label="Path scale", lo=0.05, hi=20.0, step=0.05, lab=True, ours=True,
                           group="Beyond the paper")
    reach_radius: float = _f(1.0, "the reach path's far point: its horizontal distance from the base axis "
                             "[m] (ours; path=reach only)", ours=True)
    target_offset: float = _f(0.0, "step of the target at t = 0 along +z [m]: w(t) = path(t) + offset·e_z "
                              "(ours; 0 = the paper, w(0) = f(q₀))", ours=True)
    start_joint: int = _f(0, "start pose (ours): 0 = the robot's home pose; j ≥ 1 (1-based) = the home "
                          "pose with joint j moved to start_margin inside its start_side limit", ours=True)
    start_side: str = _f("upper", "which limit of start_joint the start pose sits beside (ours)",
                         ("lower", "upper"), ours=True)
    start_margin: float = _f(0.05, "distance of start_joint from its limit at t = 0 [rad] (ours)", ours=True)
    # --- your own task and plant (ours; robots.tasks, robots.obstacles, robots.plant) --------------
    track: str = _f("position", "end-effector task: position = eq. (26)'s 3-D position (the paper); pose = "
                    "position and orientation, 6 rows (ours)", TRACKS, ours=True, ours_choices=("pose",),
                    group="Beyond the paper", label="Track", lab=True)
    obstacles: str | None = _f(None, "spheres the arm keeps safety_distance from (ours): 'x,y,z,r;…' in the "
                               "base frame [m]; a moving one 'x,y,z,r@vx,vy,vz' [m/s] (robots.obstacles)",
                               ours=True, group="Beyond the paper")
    safety_distance: float = _f(0.02, "d_s [m] kept between the arm's collision geometry and every obstacle "
                                "(ours; the velocity damper ḋ ≥ −ξ(d − d_s))", ours=True, group="Beyond the paper")
    obstacle_gain: float = _f(5.0, "ξ [1/s] of the obstacles' velocity damper ḋ ≥ −ξ(d − d_s) (ours; "
                              "Faverjon–Tournassoud; larger lets the arm approach faster)", ours=True,
                              group="Beyond the paper")
    accel_max: float | None = _f(None, "joint-acceleration bound |q̇_k − q̇_(k−1)| ≤ accel_max·dt [rad/s²] "
                                 "(ours; none = off, the paper)", ours=True, group="Beyond the paper")
    plant: str = _f("kinematic", "the plant the command drives: kinematic = q ← q + dt·u (the paper's loop); "
                    "mujoco = a simulated arm with joint servos, gravity and contacts (ours)", PLANTS, ours=True,
                    ours_choices=("mujoco",), label="Plant", lab=True, group="Beyond the paper")
    physics_substeps: int = _f(1, "plant mujoco: MuJoCo steps per control step; MuJoCo's timestep is h = "
                               "dt / physics_substeps, in [1e-6, 5e-3] s (ours; 1: h = dt = 1e-4 s, docs/PHYSICS.md)",
                               lo=1, hi=PHYSICS_SUBSTEPS_MAX, step=1, ours=True, group="Beyond the paper")
    servo_frequency: float = _f(20.0, "plant mujoco: the joint servos' natural frequency f [Hz]: kp = M_ii (2πf)², "
                                "kv = 2 M_ii (2πf) from the joint-space inertia at q0 (ours; docs/PHYSICS.md)",
                                lo=0.1, hi=1000.0, ours=True, group="Beyond the paper")
    scene_obstacles: str | None = _f(None, "plant mujoco: spheres in the physics scene only, unknown to the "
                                     "TVQP (ours; the format of obstacles): the arm may hit them (contacts)",
                                     ours=True, group="Beyond the paper")
    # --- your own arm and path (ours; robots.arms, robots.waypoints, docs/ROBOTS.md)
    urdf: str | None = _f(None, "a URDF file of a fixed-base serial arm (ours): replaces robot; needs ee_frame",
                          ours=True, group="Your arm")
    ee_frame: str | None = _f(None, "end-effector frame (with urdf: required; with robot: replaces the "
                              "shipped one)", ours=True, group="Your arm")
    package_dir: str | None = _f(None, "directories (comma-separated) where the URDF's package:// URIs "
                                 "resolve, besides the URDF's folder and its parents", ours=True, group="Your arm")
    arm_joints: str | None = _f(None, "the arm joints a,b,c, root to tip; none = every non-fixed joint on "
                                "the chain root → ee_frame; the other joints are locked", ours=True,
                                group="Your arm")
    locked: str | None = _f(None, "values of locked joints, name=value,… (none: 0) [rad or m]", ours=True,
                            group="Your arm", multi=True)
    q0: str | None = _f(None, "start pose v1,v2,… in the arm-joint order [rad or m] (a continuous joint: "
                        "its angle); none = the arm's home pose (or its URDF zero moved inside the limits)",
                        ours=True, group="Your arm")
    path_absolute: bool = _f(False, "waypoint file: the points are in the base frame; else relative "
                             "(the spline is moved so that it starts at the start pose's end effector)",
                             ours=True, group="Your arm")
    check_reach: bool = _f(True, "refuse a path that lies beyond the arm's reach before the start "
                           "(status unreachable); --no-check-reach runs into it", ours=True)
    # --- the problem (issue 22): a §5 robot experiment, or the §4 numerical example of eq. (25)
    problem: str = _f("robot", "the problem: robot = a §5 experiment (robot × path × model); eq25 = the §4 "
                      "numerical example, the TVQP of eq. (25) with the network's γ, t_c, α, ζ, noise, dt, "
                      "integrator, seed and duration (no robot: the arm's and the path's fields are unused; "
                      "app.lab.eq25_runs)", PROBLEMS, group="Problem")

    def validate(self) -> ExperimentConfig:
        """Raise ValueError naming the first bad field and its valid choices / range."""
        for f in fields(self):
            ch = f.metadata.get("choices")
            if f.metadata.get("open_choices") and is_waypoint_file(getattr(self, f.name)):
                continue
            if ch is not None and getattr(self, f.name) not in ch:
                raise ValueError(f"unknown {f.name} {getattr(self, f.name)!r}; valid: {', '.join(ch)}")
        if self.qdot_max != "urdf" and (isinstance(self.qdot_max, (str, bool)) or not (
                math.isfinite(self.qdot_max) and self.qdot_max > 0)):
            raise ValueError(f"qdot_max must be a finite number > 0 [rad/s] or 'urdf', got {self.qdot_max!r}")
        if isinstance(self.seed, bool) or not (isinstance(self.seed, (int, float)) and math.isfinite(self.seed)
                                               and float(self.seed).is_integer() and 0 <= self.seed <= SEED_MAX):
            raise ValueError(f"seed must be an integer in [0, {SEED_MAX}], got {self.seed!r}")
        positive = ("duration", "dt", "t_c", "gamma", "heart_scale", "singular_threshold", "abort_error")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("iota", "kp", "noise_amplitude", "limit_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {v!r}")
        for name in ("task_weight", "path_scale", "start_margin", "reach_radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                what = "task_weight (the soft task's μ)" if name == "task_weight" else name
                raise ValueError(f"{what} must be a finite number > 0, got {v!r}")
        if isinstance(self.target_offset, bool) or not (
                isinstance(self.target_offset, (int, float)) and math.isfinite(self.target_offset)):
            raise ValueError(f"target_offset must be a finite number [m], got {self.target_offset!r}")
        if isinstance(self.start_joint, bool) or not isinstance(self.start_joint, int) or self.start_joint < 0:
            raise ValueError(f"start_joint must be an integer ≥ 0 (0 = home pose), got {self.start_joint!r}")
        n = SPECS[self.robot].n if self.urdf is None else None  # else known once loaded (robots.pose)
        if n is not None and self.start_joint > n:
            raise ValueError(f"start_joint = {self.start_joint} but robot {self.robot} has {n} joints "
                             f"(valid: 0 … {n})")
        for name in ("kappa1", "kappa2"):
            v = getattr(self, name)
            if not (0.0 < v < 1.0):
                raise ValueError(f"{name} must be in (0, 1), got {v!r}")
        if not (0.0 < self.alpha <= 1.0):
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if self.dt >= self.duration:
            raise ValueError(f"dt must be < duration = {self.duration} s, got dt = {self.dt}")
        if isinstance(self.period, bool) or not (isinstance(self.period, (int, float)) and math.isfinite(self.period)
                                                 and self.period > 0):
            raise ValueError(f"period must be a finite number > 0 s (the path period T), got {self.period!r}")
        if self.zeta is not None and not (math.isfinite(self.zeta) and self.zeta >= 0):
            raise ValueError(f"zeta must be ≥ 0 (or None for the rule 5Δ), got {self.zeta!r}")
        spec = solvers.get_spec(self.solver_model)  # an unknown activation / composition: ValueError
        if self.model_args and isinstance(spec, solvers.Network):
            spec.vector(self.model_params(), 0.0, self.dt)  # unknown name / out of range: ValueError
        for name in ("urdf", "ee_frame", "package_dir", "arm_joints", "locked", "q0"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise ValueError(f"{name} must be text (comma-separated where it is a list) or None, got {v!r}")
        check_base_clear(parse_obstacles(self.obstacles))  # malformed, NaN/inf, r ≤ 0, base inside: ValueError
        g = self.obstacle_gain
        if isinstance(g, bool) or not (isinstance(g, (int, float)) and math.isfinite(g) and g > 0):
            raise ValueError(f"obstacle_gain ξ must be a finite number > 0 [1/s], got {g!r}")
        a = self.accel_max
        if a is not None and (isinstance(a, bool) or not (isinstance(a, (int, float)) and math.isfinite(a) and a > 0)):
            raise ValueError(f"accel_max must be a finite number > 0 [rad/s²] or none (off), got {a!r}")
        check_base_clear(parse_obstacles(self.scene_obstacles))
        ns = self.physics_substeps
        if isinstance(ns, bool) or not isinstance(ns, int) or not 1 <= ns <= PHYSICS_SUBSTEPS_MAX:
            raise ValueError(f"physics_substeps must be an integer in [1, {PHYSICS_SUBSTEPS_MAX}], got {ns!r}")
        sf = self.servo_frequency
        if isinstance(sf, bool) or not (isinstance(sf, (int, float)) and 0.1 <= sf <= 1000.0):
            raise ValueError(f"servo_frequency must be a number in [0.1, 1000] Hz, got {sf!r}")
        if self.plant == "mujoco":
            h, (lo, hi) = self.dt / ns, PHYSICS_TIMESTEP_RANGE
            if not lo <= h <= hi:
                first, last = max(1, math.ceil(self.dt / hi)), min(PHYSICS_SUBSTEPS_MAX, math.floor(self.dt / lo))
                raise ValueError(f"physics_substeps: MuJoCo's timestep dt / physics_substeps = {self.dt:g} / {ns} = "
                                 f"{h:.3g} s lies outside [{lo:g}, {hi:g}] s; choose physics_substeps in "
                                 f"[{first}, {last}]")
        sd = self.safety_distance
        if isinstance(sd, bool) or not (isinstance(sd, (int, float)) and math.isfinite(sd) and sd >= 0):
            raise ValueError(f"safety_distance must be a finite number ≥ 0 [m], got {sd!r}")
        if self.urdf is not None and not self.ee_frame:
            raise ValueError(f"ee_frame: give the end-effector frame of urdf {self.urdf} (--ee-frame NAME)")
        return self

    def for_model(self, model: str) -> ExperimentConfig:
        """This experiment with another model (a lab lineup, a comparison): the network-specific fields
        (``activation``, ``model_args``) stay with this config's own model only."""
        if model == self.model:
            return self
        return replace(self, model=model, activation=None, model_args=())

    @property
    def solver_model(self) -> str:
        """The registry name of the network run: ``model``, or ``model/activation`` (a composed network)."""
        if self.activation is None:
            return self.model
        from solvers.activations import get_activation
        from solvers.networks.compose import BASES, composed_name

        if self.model not in BASES:
            raise ValueError(f"activation applies to model {' or '.join(BASES)} (a ZNN or GNN with another Φ), "
                             f"got model {self.model!r}")
        get_activation(self.activation)
        return composed_name(self.model, self.activation)

    def model_params(self) -> ModelParams:
        """The solver parameters (γ, t_c, α, ζ) in solvers' one home; the rest keep §4's values."""
        clamp = self.euler_clamp and solvers.get_spec(self.solver_model).euler_clamp_applies
        return ModelParams(gamma=self.gamma, t_c=self.t_c, alpha=self.alpha, zeta=self.zeta,
                           euler_clamp=clamp, extra=tuple(sorted((str(k), float(v)) for k, v in self.model_args)))

    @property
    def steps(self) -> int:
        """Number of Euler steps K = round(T/dt)."""
        return int(round(self.duration / self.dt))

    def to_dict(self) -> dict:
        """The fields as a dict; ``activation``, ``model_args`` and ``problem`` only when set (so the config
        hash of a sweep row from before they existed is unchanged)."""
        d = asdict(self)
        if d["problem"] == "robot":  # the default: omitted (sweep row hashes from before it are unchanged)
            del d["problem"]
        if d["activation"] is None:
            del d["activation"]
        for name, default in _OMIT_AT_DEFAULT.items():
            if d[name] == default:
                del d[name]
        if d["model_args"]:
            d["model_args"] = [list(kv) for kv in d["model_args"]]
        else:
            del d["model_args"]
        return d


