"""Robots for kinematic control (paper §5): loading, target paths, the kinematic-control TVQP.

  specs         the robot registry (ROBOTS): panda, rizon4, ur5 (n = nq = nv from the model)
  loading       load_robot(name): Pinocchio model + URDF for meshes, with offline fallbacks
  paths         the path registry: heart, Lissajous and five-petal (eq. 28–30), reach (ours)
  kinematic_qp  the TVQP of eq. (26)–(27) in solvers' terms (a Snapshot from q, q̇, t); the soft task (ours)
  config        ExperimentConfig, the one home of every experiment parameter
  control       the control loop: a solvers.Stepper drives q̇, q integrates by forward Euler
  guard         the Euler update of q and the command guard (ours)
  results       ExperimentResult and its summary
  scenarios     named experiments: the paper's six cases and six outside its envelope
"""
