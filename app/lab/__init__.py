"""The browser lab: ``python -m app`` serves a viser page at http://127.0.0.1:8080.

A robot arm follows a target path (paper §5) while a recurrent network solves the kinematic-control
TVQP of eq. (26)–(27) on line; several networks run side by side, each on its own arm (row layout)
or on one base (overlay), with an error lens that magnifies the tracking error.

  session.py   the runs, applying settings, commands, reset, rates (no viser)
  stepping.py  the session's stepping: lock-step, pacing to real time, history rows, loop
  robot_loads.py  the session's robots, loaded in a background thread
  history.py   the bounded run history (ring buffer) behind plots, trails, lens and exports
  controls.py  the controls, generated from ExperimentConfig field metadata; paper preset, status line;
               the Guard that refuses a browser's invalid value before viser broadcasts it
  layout.py    where arms, lens insets, labels and the camera go; the pinhole projection (pure geometry)
  meshes.py    the arm's display meshes (per link, decimated)
  scene.py     the 3D scene: arms, path copies, trails, targets, lens, labels
  plots.py     the uPlot charts (residual, tracking error, per-axis error, joints)
  readouts.py  labels, the scoreboard, tables, in-band joints
  scenario.py  the scenario dropdown (robots.scenarios, when present)
  obstacles.py the obstacle set (ours): add / remove, drags and their velocity, the runs' update, clearance
  obstacle_panel.py  the spheres with gizmos, the obstacle panel and the clearance tab (ours)
  triads.py    orientation triads at the end effector and the target (ours)
  export.py    CSV / NPZ / PNG
  replay.py    the HTML replay: viser's recorded scene with the residual and tracking-error plots in sync
  errors.py    the lab's error log (tracebacks to stderr and the page)
  memory.py    glibc's malloc arenas capped, free pages trimmed after exports and replays
  view.py      Lab: the page around a Session (update: apply, step, push)
  gui.py       the Lab's panel: folders and controls, each next to its handler
  uploads.py   the Lab's uploads (URDF, waypoints CSV)
  push.py      the Lab's frames: scene, labels, plots, readouts in one batch
  downloads.py the Lab's exports and replay requests
  netparams.py the networks' own declared parameters as controls (live into prm, or a new run)
  netupload.py a network file uploaded (--allow-upload-code): checked, compiled in the stepping process
  startpose.py the start-pose sliders (one per arm joint)
  eq25_view.py, eq25_session.py, eq25_runs.py, eq25_plots.py, eq25_switch.py
               the paper's §4 example live (--problem eq25): page, runs, plots, the robot ↔ eq. (25) switch
  montecarlo.py, montecarlo_panel.py  "Run N seeds": a background dask sweep, its box plot and zip
  worker.py, remote.py, remote_child.py, remote_channel.py  the stepping process: parent side, child side, pipe
  server.py    LabLoop, the flags and main()
"""

from .server import LAB_DEFAULT_ALSO, LAB_DEFAULTS, LabLoop, build_parser, main, make_lab
from .session import Session
from .view import LAB_MODELS, REPLAY_DIR, Lab

__all__ = ["Lab", "LabLoop", "Session", "main", "make_lab", "build_parser", "LAB_MODELS", "LAB_DEFAULTS",
           "LAB_DEFAULT_ALSO", "REPLAY_DIR"]
