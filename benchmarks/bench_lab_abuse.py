"""Abuse the browser lab for --seconds and print its memory growth (no browser needed).

A real lab (viser server, LabLoop with its stepping thread and child process, as ``python -m app``)
gets two bare websocket clients (``tests.viser_raw_client``: they speak viser's wire format and
drain what the server sends, as two browsers would), and --threads threads send random GUI input
through them: valid and invalid values (NaN, ±inf, ±1e30, out of range, unknown options) for every
control, model checkboxes, layout/lens/plot dropdowns, Play/Reset/Single step, the CSV/NPZ/PNG
downloads and the HTML replay. Every 5 s it samples the resident size of the lab's process tree by
role (:func:`roles_rss`: the lab's process, its stepping process, and the Monte-Carlo's dask
workers); it prints the samples, the growth of the first two over the last two thirds of the run
(the goal is ≤ 30 MB, issue 22; the dask workers exist only while a sweep runs and are reported
beside it, peak and at the end), whether a client lost its connection, and how many values the
lab refused. ``--workbench`` puts the workbench's features in use (docs/WORKBENCH.md): a plugin
network and a composed one in the run (their parameter controls join the abused inputs, as do the
start-pose sliders), and every ``--upload-every`` s a network file uploaded (two versions of one
file in turn, and a broken file), as with ``--allow-upload-code``.

    python -m benchmarks.bench_lab_abuse [--seconds 120] [--threads 5] [--models sptc-an-foznn,qp] [--workbench]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import random
import tempfile
import threading
import time
from pathlib import Path

INVALID_NUMBERS = (math.nan, math.inf, -math.inf, 1e30, -1e30, 2.0 ** 70, -1.0, 1e12)
INVALID_OPTIONS = ("", "kuka", "nan", "1e30", "x" * 200)


def own_rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def roles_rss(stepping_pid: int | None) -> dict[str, int]:
    """Resident set size [B] of this process tree by role: ``lab`` (this process: the server, its
    threads, the Monte-Carlo's dask scheduler), ``stepping`` (the stepping process, pid
    ``stepping_pid``) and ``sweep`` (every other descendant: the Monte-Carlo's dask workers, which
    exist while a sweep runs and return their memory to the system when it ends)."""
    out = {"lab": own_rss(), "stepping": 0, "sweep": 0}
    try:
        import psutil
    except ImportError:
        return out
    for child in psutil.Process().children(recursive=True):
        try:
            rss = child.memory_info().rss
        except psutil.Error:
            continue
        out["stepping" if child.pid == stepping_pid else "sweep"] += rss
    return out


def gui_inputs(lab) -> list[tuple[object, str]]:
    """(handle, kind) of every input the page offers: number, slider, dropdown, checkbox, button."""
    import viser

    kinds = ((viser.GuiButtonHandle, "button"), (viser.GuiDropdownHandle, "dropdown"),
             (viser.GuiCheckboxHandle, "checkbox"), (viser.GuiSliderHandle, "number"),
             (viser.GuiNumberHandle, "number"))
    out = []
    for h in list(lab.server.gui._gui_input_handle_from_uuid.values()):
        if getattr(h, "disabled", False) and not isinstance(h, viser.GuiButtonHandle):
            continue
        for cls, kind in kinds:
            if isinstance(h, cls):
                out.append((h, kind))
                break
    return out


def random_value(h, kind: str, rng: random.Random):
    """A value for handle h: valid about half the time, else one no control may accept."""
    if kind == "button":
        return True
    if kind == "checkbox":
        return rng.random() < 0.5
    if kind == "dropdown":
        return rng.choice(tuple(h.options)) if rng.random() < 0.6 else rng.choice(INVALID_OPTIONS)
    if rng.random() < 0.5:
        return rng.choice(INVALID_NUMBERS)
    v = float(h.value) if math.isfinite(float(h.value)) else 1.0
    v *= rng.choice((0.5, 0.8, 1.0, 1.25, 2.0))
    lo, hi = getattr(h, "min", None), getattr(h, "max", None)
    if lo is not None:
        v = max(v, lo)
    if hi is not None:
        v = min(v, hi)
    # (an integer step: a whole number, while one fits msgpack's int; a field that took 1e30 gives 2e30)
    return round(v) if getattr(h, "step", None) == 1 and abs(v) < 2.0 ** 63 else v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--threads", type=int, default=5)
    ap.add_argument("--models", default="sptc-an-foznn,qp")
    ap.add_argument("--rate", type=float, default=20.0, help="inputs per second per thread")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip", default="", help="leave out the inputs whose label contains one of these "
                    "comma-separated words (e.g. 'Download,replay')")
    ap.add_argument("--arenas", type=int, default=None,
                    help="glibc malloc arenas (default: the lab's, app.lab.memory.MALLOC_ARENAS; 0: glibc's default)")
    ap.add_argument("--workbench", action="store_true",
                    help="the workbench's features in use: my-znn (examples/my_znn.py) and znn/sign-bi-power in "
                         "the run, network uploads every --upload-every s")
    ap.add_argument("--upload-every", type=float, default=10.0, help="[s] between two network uploads (--workbench)")
    ap.add_argument("--jumps", type=float, default=0.0, metavar="MB",
                    help="sample the lab's process at 10 Hz and print the inputs of the 3 s before each rise of "
                         "at least MB between two samples (0: off)")
    ap.add_argument("--trace", action="store_true",
                    help="print tracemalloc's largest Python allocation growth over the last two thirds")
    args = ap.parse_args(argv)

    import viser

    import app.lab.view as view_module
    from app.lab.memory import MALLOC_ARENAS, limit_malloc_arenas

    arenas = MALLOC_ARENAS if args.arenas is None else args.arenas
    if arenas:
        limit_malloc_arenas(arenas)  # as python -m app does
    from app.lab import Lab, LabLoop
    from robots.control import ExperimentConfig
    from tests.conftest import free_port
    from tests.viser_raw_client import RawClient

    view_module.REPLAY_DIR = Path(tempfile.mkdtemp(prefix="lab-abuse-replays-"))
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    uploads: list[tuple[str, bytes]] = []
    if args.workbench:
        import solvers
        from solvers.plugins import load_file

        root = Path(__file__).resolve().parents[1]
        load_file(root / "examples" / "my_znn.py")
        solvers.get_spec("znn/sign-bi-power")  # registered on first use
        models += [m for m in ("my-znn", "znn/sign-bi-power") if m not in models]
        text = (root / "examples" / "my_znn.py").read_text().replace('name="my-znn"', 'name="bench-upload"')
        uploads = [("bench_upload.py", text.encode()),
                   ("bench_upload.py", text.replace('Param("beta", 1.0', 'Param("beta", 2.0').encode()),
                   ("bench_broken.py", b"import math\n\nNETWORK = math.nope\n")]
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    lab = Lab(server, ExperimentConfig(model=models[0]), models, allow_upload_code=args.workbench)
    loop = LabLoop(lab)
    loop.start()
    url = f"http://127.0.0.1:{port}"
    clients = [RawClient(url), RawClient(url)]
    skip = [w for w in args.skip.split(",") if w]
    inputs = [(h, k) for h, k in gui_inputs(lab) if not any(w in str(h.label) for w in skip)]
    ints = [h.label for h, kind in inputs if kind == "number" and type(h.value) is int]
    stop = threading.Event()
    sent = [0] * args.threads
    errors: list[str] = []

    recent: collections.deque = collections.deque(maxlen=400)  # (time, label, value) of the inputs sent

    def abuse(i: int) -> None:
        rng = random.Random(args.seed * 1000 + i)
        while not stop.is_set():
            h, kind = rng.choice(inputs)
            try:
                value = random_value(h, kind, rng)
                rng.choice(clients).set_value(h, value)
                recent.append((time.monotonic(), str(h.label), value))
                sent[i] += 1
            except Exception as exc:  # noqa: BLE001 - a closed connection: counted, reported
                errors.append(f"{type(exc).__name__}: {exc}")
                if len(errors) > 100:
                    return
            stop.wait(rng.expovariate(args.rate))

    upload_results: list[str] = []

    def upload() -> None:  # as the upload button's callback does (viser's thread)
        k = 0
        while not stop.wait(args.upload_every):
            name, content = uploads[k % len(uploads)]
            k += 1
            recent.append((time.monotonic(), "(upload)", name))
            try:
                lab.upload_network(name, content)
            except Exception as exc:  # noqa: BLE001 - reported
                errors.append(f"upload {type(exc).__name__}: {exc}")
            upload_results.append(lab.md_net.content[:2])

    threads = [threading.Thread(target=abuse, args=(i,), daemon=True) for i in range(args.threads)]
    if uploads:
        threads.append(threading.Thread(target=upload, daemon=True))

    def jumps() -> None:
        last = own_rss()
        while not stop.wait(0.1):
            now = own_rss()
            if now - last >= args.jumps * 1e6:
                t = time.monotonic()
                print(f"  jump +{(now - last) / 1e6:.1f} MB at {t - t0:.1f} s, after:", flush=True)
                for tk, label, value in list(recent):
                    if t - tk <= 3.0:
                        print(f"    {tk - t:+.2f} s {label} = {value!r}"[:160], flush=True)
            last = now

    if args.jumps > 0:
        threads.append(threading.Thread(target=jumps, daemon=True))
    def stepping_pid() -> int | None:
        proc = getattr(lab.session.remote, "_proc", None)
        return getattr(proc, "pid", None)

    t0 = time.monotonic()
    samples: list[tuple[float, dict[str, int]]] = [(0.0, roles_rss(stepping_pid()))]
    for th in threads:
        th.start()
    snap0 = None
    try:
        while (t := time.monotonic() - t0) < args.seconds:
            time.sleep(min(5.0, args.seconds - t))
            roles = roles_rss(stepping_pid())
            samples.append((time.monotonic() - t0, roles))
            if args.trace and snap0 is None and samples[-1][0] >= args.seconds / 3:
                import tracemalloc

                tracemalloc.start(8)
                snap0 = tracemalloc.take_snapshot()
            mc = getattr(getattr(lab, "montecarlo", None), "mc", None)
            print(f"[{samples[-1][0]:6.1f} s] RSS lab {roles['lab'] / 1e6:6.1f} MB + stepping "
                  f"{roles['stepping'] / 1e6:6.1f} MB = {(roles['lab'] + roles['stepping']) / 1e6:6.1f} MB · sweep "
                  f"workers {roles['sweep'] / 1e6:6.1f} MB ({getattr(mc, 'status', '-')}) · inputs {sum(sent)} · "
                  f"refused {lab.controls.guard.count} · run #{lab.run_id} · clients {len(server.get_clients())}",
                  flush=True)
    finally:
        stop.set()
        for th in threads:
            th.join(5.0)
    if snap0 is not None:
        import tracemalloc

        top = tracemalloc.take_snapshot().compare_to(snap0, "traceback")[:8]
        tracemalloc.stop()
        for stat in top:
            print(f"{stat.size_diff / 1e6:+8.2f} MB in {stat.count_diff:+d} blocks:")
            print("\n".join("      " + line for line in stat.traceback.format()[-8:]))
    i3 = next(i for i, (t, _) in enumerate(samples) if t >= args.seconds / 3)
    (_, third), (_, end) = samples[i3], samples[-1]

    def grew(*roles: str) -> float:
        return round(sum(end[r] - third[r] for r in roles) / 1e6, 1)

    growth = grew("lab", "stepping")

    def peak(lo: float, hi: float) -> float:  # the largest lab + stepping sample in [lo, hi) of the run
        vals = [r["lab"] + r["stepping"] for t, r in samples if lo * args.seconds <= t < hi * args.seconds + 1e-9]
        return max(vals) if vals else math.nan

    # a saw-tooth (the stepping process replaced when it grew) bounded from above: its peak stays put
    peak_growth = round((peak(2 / 3, 1.01) - peak(1 / 3, 2 / 3)) / 1e6, 1)
    closed = [c.closed for c in clients if c.closed]
    summary = {"seconds": args.seconds, "threads": args.threads, "models": models, "arenas": arenas or "glibc",
               "workbench": args.workbench, "uploads": len(upload_results), "upload_id": lab.session.upload_id,
               "stepping_processes_replaced": lab.session.recycled,
               "inputs": sum(sent),
               "refused": lab.controls.guard.count,
               "rss_start_mb": round((samples[0][1]["lab"] + samples[0][1]["stepping"]) / 1e6, 1),
               "rss_at_one_third_mb": round((third["lab"] + third["stepping"]) / 1e6, 1),
               "rss_end_mb": round((end["lab"] + end["stepping"]) / 1e6, 1),
               "growth_last_two_thirds_mb": growth,
               "peak_growth_last_third_vs_middle_third_mb": peak_growth,
               "lab_process_growth_last_two_thirds_mb": grew("lab"),
               "stepping_process_growth_last_two_thirds_mb": grew("stepping"),
               "sweep_workers_peak_mb": round(max(r["sweep"] for _, r in samples) / 1e6, 1),
               "sweep_workers_end_mb": round(end["sweep"] / 1e6, 1),
               "connections_closed": closed,
               "send_errors": len(errors), "send_error_examples": sorted(set(errors))[:3], "int_fields": ints,
               "replays": len(list(view_module.REPLAY_DIR.iterdir())),
               "log_errors": lab.log.count, "log": lab.log.summaries(3)}
    print(f"RSS growth over the last two thirds: {growth:.1f} MB (goal ≤ 30 MB; the lab's process "
          f"{grew('lab'):+.1f} MB, its stepping process {grew('stepping'):+.1f} MB; the Monte-Carlo's dask "
          f"workers, which end with their sweep, not counted: peak {summary['sweep_workers_peak_mb']} MB, "
          f"{summary['sweep_workers_end_mb']} MB at the end); the peak of the last third above the middle "
          f"third's: {peak_growth:+.1f} MB; connections closed: {len(closed)}; inputs {sum(sent)}, "
          f"refused {lab.controls.guard.count}")
    print(json.dumps(summary, default=str))
    for c in clients:
        c.close()
    loop.stop()
    loop.join(5.0)
    server.stop()
    return 0 if not closed else 1


if __name__ == "__main__":
    raise SystemExit(main())
