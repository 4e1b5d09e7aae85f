"""Robots for kinematic control (paper §5): loading, target paths, the kinematic-control TVQP.

  loading       load_robot("panda" | "rizon4"): Pinocchio model + URDF for meshes, with offline fallbacks
  paths         heart, Lissajous and five-petal paths (eq. 28–30) with analytic derivatives
  kinematic_qp  the TVQP of eq. (26)–(27) in solvers' terms (a Snapshot from q, q̇, t)
  control       the control loop: a solvers.Stepper drives q̇, q integrates by forward Euler
"""
