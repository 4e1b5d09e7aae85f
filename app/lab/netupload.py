"""A network file uploaded in the lab (issue 22, part 2; ours): checked like ``--plugin``, compiled
in the stepping process, then added to the model list.

An upload is code that runs on the server, so it is off unless the lab is started with
``--allow-upload-code`` (docs/WORKBENCH.md says why; the lab's default host stays 127.0.0.1).

The steps, and where they run:

1. the lab process (the upload's callback, :func:`read_upload`): the file is a ``.py`` of at most
   ``MAX_BYTES``, UTF-8; it is written to ``UPLOAD_DIR/<name>.py`` (the same file name again replaces
   it: the network keeps its name) and given the load checks of ``--plugin``
   (``solvers.plugins.check_file``: executed, NETWORK / NETWORKS found, every function run as plain
   Python on random inputs), nothing registered yet;
2. the stepping process (``app.lab.remote``, in a thread of its own, so the runs go on stepping
   beside the compile; in the lab process when there is no child): :func:`check_network_file`
   registers it, compiles its kernel (``solvers.plugins.compile_check``) and compares the compiled ẏ
   with plain numpy (``solvers.check.check_rhs``, 24 cases, ≤ 1e-10); on a failure the registry is
   put back as it was;
3. the lab process (``app.lab.uploads``): on success the network is registered here too and joins
   the model list; runs of a network it replaced restart with the new code. An error is shown in
   the panel with the file's line; the lab keeps the networks it had.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path

MAX_BYTES = 256 * 1024  # an uploaded network file's size limit (a network is a page of code)
UPLOAD_DIR = Path(tempfile.gettempdir()) / "tvqp-lab-networks"  # where uploads are written (by file name)


def read_upload(name: str, content: bytes) -> tuple[Path, str]:
    """Write the upload to UPLOAD_DIR and return (its path, its text); ValueError says why not."""
    stem = Path(name or "").name
    if not stem.endswith(".py") or stem == ".py":
        raise ValueError(f"{name!r}: a network file must be a Python file (.py)")
    if len(content) > MAX_BYTES:
        raise ValueError(f"{name}: {len(content)} bytes, more than the {MAX_BYTES} a network file may have")
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: not UTF-8 text ({exc})") from None
    UPLOAD_DIR.mkdir(parents=True, exist_ok=True)
    path = UPLOAD_DIR / stem
    if not (path.is_file() and path.read_text() == text):  # the same text: numba's cache stays valid (mtime)
        path.write_text(text)
    return path, text


def _fn_line(net, text: str = "") -> str:
    """"activation at line N" of the network's own function (for a message naming the file's line)."""
    for fn in (net.activation, net.pre, net.gain):
        if fn is not None:
            code = getattr(getattr(fn, "py_func", fn), "__code__", None)
            if code is not None and code.co_filename == net.file:
                return f" ({getattr(fn, '__name__', 'its function')} at line {code.co_firstlineno})"
    return ""


def check_network_file(where: str, text: str) -> tuple[bool, str, list[str]]:
    """Register the networks of the file (its text), compile them and check ẏ against numpy.
    Returns (passed, what was checked or why it failed, the networks' names); a failure leaves the
    registry as it was."""
    from solvers import models as _m
    from solvers import plugins
    from solvers.check import check_rhs

    before = dict(_m.MODELS)
    loaded = set(plugins.LOADED)
    names: list[str] = []
    try:
        nets = plugins.load_file(where, text=text, check=True)
        names = [n.name for n in nets]
        done = []
        for n in nets:
            try:
                plugins.compile_check(n, where)
            except plugins.PluginError as exc:
                raise plugins.PluginError(f"{exc}{_fn_line(n)}") from None
            ok, msg = check_rhs(n.name)
            if not ok:
                raise plugins.PluginError(f"{where}: {n.name}: the compiled ẏ differs from numpy: {msg}{_fn_line(n)}")
            done.append(f"{n.name}: ẏ vs numpy, {msg}")
        return True, "; ".join(done), names
    except Exception as exc:  # noqa: BLE001 - any failure of the uploaded code is reported, the lab goes on
        for name in set(_m.MODELS) - set(before):
            del _m.MODELS[name]
        for name, spec in before.items():
            if _m.MODELS.get(name) is not spec:
                _m.MODELS[name] = spec
        for key in set(plugins.LOADED) - loaded:
            del plugins.LOADED[key]
        text = str(exc) if isinstance(exc, ValueError) else f"{where}: {type(exc).__name__}: {exc}"
        return False, text, names


class Checks:
    """One upload check at a time in a thread (the stepping process's, or the lab's): :meth:`start`,
    then :meth:`poll` until it returns the result (None meanwhile)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._result: tuple[bool, str, list[str]] | None = None

    @property
    def busy(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, where: str, text: str) -> None:
        with self._lock:
            if self.busy:
                raise ValueError("an upload is being checked; wait for its result")
            self._result = None
            self._thread = threading.Thread(target=self._run, args=(where, text), name="lab-upload-check",
                                            daemon=True)
            self._thread.start()

    def _run(self, where: str, text: str) -> None:
        result = check_network_file(where, text)
        with self._lock:
            self._result = result

    def poll(self) -> tuple[bool, str, list[str]] | None:
        """The result once (then None again); None while the check runs."""
        with self._lock:
            result, self._result = self._result, None
            return result


class SessionUploads:
    """Mixin of :class:`app.lab.session.Session`: an uploaded network's check (step 2 of the module
    docstring) started and polled from the stepping thread (``advance``), in the stepping process
    when there is one, else in a thread here. The result: ``upload_result`` (where, text, passed,
    message, names), ``upload_id`` +1 for each."""

    POLL = 0.25  # [s] between two polls of a check in progress

    def _init_uploads(self) -> None:
        self._force_next = False  # the next apply restarts the runs even if the settings are the same
        self._upload_wanted: tuple[str, str] | None = None
        self._upload_running: tuple[str, str, object] | None = None  # (where, text, remote or Checks)
        self._upload_polled = -1e300
        self._local_checks = Checks()
        self.upload_result: tuple[str, str, bool, str, list[str]] | None = None
        self.upload_id = 0

    def check_upload(self, where: str, text: str) -> None:
        """Queue the check of an uploaded network file (any thread; a newer upload replaces a queued one)."""
        self._upload_wanted = (where, text)

    @property
    def upload_busy(self) -> bool:
        return self._upload_wanted is not None or self._upload_running is not None

    def restart_soon(self) -> None:
        """Restart the runs at the next frame even if the settings did not change (a replaced network)."""
        self._force_next = True
        self._dirty_at = -1e300

    def _upload_done(self, where: str, text: str, result) -> None:
        self.upload_result = (where, text, *result)
        self.upload_id += 1
        self.version += 1

    def _poll_upload(self, now: float) -> None:
        if self._upload_running is None and self._upload_wanted is not None:
            (where, text), self._upload_wanted = self._upload_wanted, None
            runner = self.remote if self.remote is not None else self._local_checks
            try:
                runner.upload(where, text) if runner is self.remote else runner.start(where, text)
            except (RuntimeError, ValueError) as exc:
                self._upload_done(where, text, (False, f"{where}: the check could not start: {exc}", []))
                return
            self._upload_running, self._upload_polled = (where, text, runner), now
            return
        if self._upload_running is None or now - self._upload_polled < self.POLL:
            return
        where, text, runner = self._upload_running
        self._upload_polled = now
        try:
            if runner is not self.remote and runner is not self._local_checks:
                raise RuntimeError("the stepping process was restarted during the check")
            result = runner.upload_status() if runner is self.remote else runner.poll()
        except RuntimeError as exc:
            result = (False, f"{where}: the check failed in the stepping process: {exc}", [])
        if result is not None:
            self._upload_running = None
            self._upload_done(where, text, tuple(result))
