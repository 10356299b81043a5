"""Child processes of the launchers (``tiltrotor launch``, ``tiltrotor fly --processes``,
bench/bench_loop.py): the environment, a namespace per launch, the node command line, a
process group per node with the parent-death signal, and clean stopping on SIGINT /
SIGTERM / SIGHUP.

* :func:`ros_env`: DDS on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless
  set), a ``ROS_DOMAIN_ID`` of the launcher's own (1 + pid % 100) unless set, and a
  ``PYTHONPATH`` that lets the children import the same suite packages as this process.
* :func:`default_namespace` (``/tilt_<pid>_<n>``), :func:`check_namespace`.
* :func:`node_command`: ``ros2 run PKG EXE`` where ros2cli exists, else the console
  script, else ``python -m MODULE``.
* :class:`Processes`: each node in its own session (process group), its output in
  ``LOG_DIR/NAME.log``, told to terminate when the launcher dies (Linux
  ``PR_SET_PDEATHSIG``); :meth:`Processes.stop` sends SIGINT, then SIGTERM, then SIGKILL.
* :func:`install_stop_signals`: SIGTERM and SIGHUP raise :class:`LaunchInterrupted`
  (a KeyboardInterrupt) in the main thread, so every ``finally`` stops the nodes.
"""
from __future__ import annotations

import ctypes
import itertools
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = ["ros_env", "default_namespace", "check_namespace", "die_with_parent", "LaunchInterrupted",
           "install_stop_signals", "restore_signals", "node_command", "NODE_MODULES", "log", "Processes"]


def ros_env() -> dict:
    from tilt_msgs_py.ros_setup import localhost_default

    localhost_default()
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env = dict(os.environ)
    # The child processes must import the same suite packages as this process, also when
    # it runs from a source checkout rather than an installed environment.
    import tilt_model
    import tilt_msgs_py
    import tilt_surrogate

    import tilt_optimizer

    roots = [str(Path(m.__file__).resolve().parent.parent)
             for m in (tilt_model, tilt_surrogate, tilt_optimizer, tilt_msgs_py)]
    old = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(roots + ([old] if old else [])))
    return env


_LAUNCH_COUNTER = itertools.count()


def default_namespace() -> str:
    """A namespace no other launch on this machine uses: ``/tilt_<pid>_<n>``."""
    return f"/tilt_{os.getpid()}_{next(_LAUNCH_COUNTER)}"


def check_namespace(ns: str) -> str:
    ns = "/" + str(ns).strip().strip("/")
    if ns == "/" or not all(part and (part[0].isalpha() or part[0] == "_") and
                            all(c.isalnum() or c == "_" for c in part) for part in ns[1:].split("/")):
        raise ValueError(f"--namespace {ns!r} is not a valid ROS namespace (letters, digits, '_', "
                         "parts separated by '/', each starting with a letter or '_', not '/')")
    return ns


def die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to send SIGTERM to this child when the launcher dies (even by SIGKILL)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


class LaunchInterrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP reached the launcher: stop cleanly, as for Ctrl-C (``signum``:
    the signal, so the command exits 128 + signum as a shell reports it)."""

    def __init__(self, message: str = "", signum: int = int(signal.SIGTERM)):
        super().__init__(message)
        self.signum = int(signum)


def install_stop_signals():
    """SIGTERM and SIGHUP raise :class:`LaunchInterrupted` in the main thread (so every
    ``finally`` runs and the nodes are stopped); returns the handlers to restore."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(signum, _frame):
        raise LaunchInterrupted(f"launch stopped by {signal.Signals(signum).name}", signum)

    old = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            old[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):
            pass
    return old


def node_command(pkg: str, exe: str, ros_args: list[str]) -> list[str]:
    if shutil.which("ros2"):
        return ["ros2", "run", pkg, exe, "--ros-args", *ros_args]
    here = Path(sys.executable).parent / exe
    if here.exists():
        return [str(here), "--ros-args", *ros_args]
    found = shutil.which(exe)
    if found:
        return [found, "--ros-args", *ros_args]
    module = NODE_MODULES.get(exe, f"{pkg}.{exe}")
    return [sys.executable, "-m", module, "--ros-args", *ros_args]


#: node executables whose module is not ``<pkg>.<exe>``
NODE_MODULES = {"optimizer_node": "tilt_optimizer.ros.optimizer_node"}


def log(msg: str, quiet: bool) -> None:
    if not quiet:
        sys.stderr.write(f"[launch] {msg}\n")
        sys.stderr.flush()


class Processes:
    def __init__(self, log_dir: Path, quiet: bool):
        self.procs: list[tuple[str, subprocess.Popen, object]] = []
        self.log_dir = log_dir
        self.quiet = quiet
        self.groups: dict[str, str] = {}  # node name -> group of interchangeable nodes
        self.lost: dict[str, int] = {}  # nodes of a group that exited while others ran on

    def start(self, name: str, cmd: list[str], env: dict, group: str | None = None):
        """Start node ``name``.  Nodes of one ``group`` (the model nodes of
        ``--model-nodes K``) stand in for each other: :meth:`check_alive` lets one exit
        while another of its group runs."""
        if group is not None:
            self.groups[name] = group
        self.log_dir.mkdir(parents=True, exist_ok=True)
        fh = open(self.log_dir / f"{name}.log", "w")
        log(f"starting {name}: {' '.join(cmd)}", self.quiet)
        p = subprocess.Popen(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             start_new_session=True,
                             preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
        self.procs.append((name, p, fh))
        return p

    def check_alive(self):
        """Raise when a node has exited, unless it belongs to a group (the model nodes of
        ``--model-nodes K``) in which another node still runs: then it is logged once and
        listed in :attr:`lost`, and the model client sends that node's share of each batch
        to the others (``RosModelPlant`` fails over to a ready node). The log's path is
        absolute."""
        for name, p, _ in self.procs:
            if p.poll() is None or name in self.lost:
                continue
            log_file = (self.log_dir / (name + ".log")).resolve()
            group = self.groups.get(name)
            others = [n for n, q, _ in self.procs
                      if n != name and group is not None and self.groups.get(n) == group and q.poll() is None]
            if not others:
                raise RuntimeError(f"{name} exited early with status {p.returncode}; see {log_file}")
            self.lost[name] = p.returncode
            log(f"{name} exited with status {p.returncode} (see {log_file}); the run goes on with "
                f"{', '.join(others)}", self.quiet)

    def stop(self):
        for sig, wait in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0)):
            alive = [(n, p) for n, p, _ in self.procs if p.poll() is None]
            if not alive:
                break
            for _, p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for _, p in alive:
                try:
                    p.wait(timeout=max(0.05, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for _, _, fh in self.procs:
            fh.close()
        return {n: p.returncode for n, p, _ in self.procs}


def restore_signals(old: dict) -> None:
    """Put back the handlers :func:`install_stop_signals` replaced."""
    for sig, h in old.items():
        signal.signal(sig, h)
