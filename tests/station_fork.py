"""The real `station` command in a process of its own, without paying for its imports.

A fault-matrix case runs `station scan --sim` as a separate process (its signals, exit
status and stdio are what a shell sees), and about half of such a run's CPU was the
fresh interpreter importing numpy, scipy, Open3D, typer and the station (1.0-1.3 s of
2.2-2.6 s). Here a server process imports those once; each run is a child forked from it
that calls the same entry point as the installed script (`station.cli.app:main`) with
its own argv, environment, working directory and stdio, and exits as an interpreter
would (non-daemon threads joined, atexit run, streams flushed; a signal that kills it is
reported as `-signum`, as `subprocess` does). The child is a real process: it signals
itself, installs its own handlers, is killed by SIGKILL. What is not exercised is a
fresh interpreter's start-up, which one matrix case (`run_fresh`: the installed script)
and tests/station/test_cli_reliability.py (`python -m station.cli.app`) still cover.

The simulated camera's renders (drivers/sim/render_cache.py) and the procedural scenes
(drivers/sim/scene_cache.py) are shared the same way: a child hands the renders and scenes
it made back to the server as it exits, and the server keeps them (the caches' own exact
keys and bounds), so the next children inherit them with the rest of its memory instead
of building the same tree's scene and ray-casting it from the same pose again.

The server is started on first use, one per test process (xdist worker), with the
environment of that first call: a console's width is fixed when rich creates it at
import (`station.cli.common`), so a run asking for another `COLUMNS` than the server's,
or any run when the server cannot start, takes a fresh interpreter instead.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

# What `station scan --sim [--process]`, its resume and `station sessions` import: loaded
# once in the server, not in each run (a run that imports more still works, only slower).
PRELOAD = ("station.cli.commands", "station.cli.scan_cmd", "station.cli.scan_runner",
           "station.cli.sim_wiring", "station.processing", "station.session_index",
           "station.scan_controller", "station.session_loader", "station.report",
           "station.calibration_usage", "station.interrupts", "calibration.store",
           "calibration.intrinsics", "pipeline.registration", "pipeline.reconstruction",
           "pipeline.view_cloud", "pipeline.depth_points", "pipeline.fine_registration",
           "pipeline.sphere_detection", "pipeline.two_ball_registration",
           "geometry.kinect_color_map", "rich.live", "rich.table", "rich.panel",
           "rich.logging", "rich.status", "zoneinfo", "drivers.sim.open3d_import",
           "drivers.sim.scene_cache", "station.cli.scan_display")
# Private modules a run imports that differ between releases of the library (typer 0.29+
# has `_adapters`, 0.28 a vendored click): preloaded where the installed one has them. A
# required name that is missing stops the server, and every run then falls back to a
# fresh interpreter (about 1.5 s of CPU more a run; test_fork_server.py catches that).
PRELOAD_IF_PRESENT = ("typer._adapters", "typer._click.decorators")


@dataclass
class Completed:
    returncode: int
    stdout: str
    stderr: str
    cpu_s: float | None = None  # user + sys of the run (a forked one), for measuring
    renders_inherited: int | None = None  # simulated renders the forked run started with
    scenes_inherited: int | None = None  # simulated scenes the forked run started with


def run_fresh(args: list[str], env: dict[str, str], cwd: Path, timeout: float) -> Completed:
    """The installed `station` script (the venv's, beside this interpreter) in a new
    interpreter."""
    script = Path(sys.executable).parent / "station"
    proc = subprocess.run([str(script), *args], env=env,
                          capture_output=True, text=True, timeout=timeout, cwd=cwd)
    return Completed(proc.returncode, proc.stdout, proc.stderr)


def run_station(args: list[str], env: dict[str, str], cwd: Path,
                timeout: float) -> Completed:
    """`station ARGS` in a child of the preloaded server (a fresh interpreter if the
    server is unavailable or was started with another console width)."""
    server = _server(env)
    if server is None or server.columns != env.get("COLUMNS"):
        return run_fresh(args, env, cwd, timeout)
    return server.run(args, env, cwd, timeout)


class _Server:
    def __init__(self, env: dict[str, str]) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="station-fork-"))
        self.address = str(self.dir / "sock")
        self.columns = env.get("COLUMNS")
        # The per-run settings (a fault to deliver, where to log the board) are the
        # child's, from its own environment; the server itself runs no scan.
        server_env = {k: v for k, v in env.items() if not k.startswith("JUJUBE_SIM_")}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.station_fork", self.address], env=server_env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=(self.dir / "server.log").open("w"), cwd=Path(__file__).parent.parent)
        deadline = time.monotonic() + 60
        while not (self.dir / "ready").exists():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the station fork server did not start: "
                                   + (self.dir / "server.log").read_text())
            time.sleep(0.02)

    def run(self, args: list[str], env: dict[str, str], cwd: Path,
            timeout: float) -> Completed:
        out, err = self.dir / "stdout", self.dir / "stderr"
        request = {"args": args, "env": env, "cwd": str(cwd), "stdout": str(out),
                   "stderr": str(err)}
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
            conn.connect(self.address)
            conn.sendall(json.dumps(request).encode() + b"\n")
            replies = conn.makefile("r")
            pid = json.loads(replies.readline())["pid"]
            conn.settimeout(timeout)
            try:
                line = replies.readline()
            except TimeoutError:
                os.kill(pid, signal.SIGKILL)
                raise subprocess.TimeoutExpired(["station", *args], timeout) from None
            reply = json.loads(line)
        return Completed(reply["returncode"], out.read_text(), err.read_text(), reply["cpu_s"],
                         reply["renders"], reply["scenes"])

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(10)


_servers: list[_Server | None] = []


def _server(env: dict[str, str]) -> _Server | None:
    if not _servers:
        try:
            server: _Server | None = _Server(env)
        except (OSError, RuntimeError) as exc:
            sys.stderr.write(f"station fork server unavailable, fresh interpreters: {exc}\n")
            server = None
        _servers.append(server)
        if server is not None:
            atexit.register(server.stop)
    return _servers[0]


# The server side (python -m tests.station_fork ADDRESS).

def _serve(address: str) -> None:
    import importlib
    import importlib.util

    for name in PRELOAD:
        importlib.import_module(name)
    for name in PRELOAD_IF_PRESENT:
        try:
            present = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # its parent package is not there either
            present = False
        if present:
            importlib.import_module(name)
    from drivers.sim import kinect_sim
    from drivers.sim.kinect_sim import SHARED_RENDERS
    from drivers.sim.open3d_import import import_open3d
    from drivers.sim.scene_cache import SHARED_SCENES
    from geometry.kinect_color_map import color_rays
    from geometry.kinect_params import default_camera_params
    from geometry.kinect_undistort import raw_pixel_coordinates, undistortion_map

    import_open3d()
    # The read-only per-pixel tables of the simulated camera's parameters (pure functions,
    # cached per process): 0.3 s of every run's CPU otherwise. Nothing that starts a
    # thread or an Open3D ray-casting scene runs here: a fork copies only this thread.
    params = default_camera_params()
    kinect_sim._raw_order_rays(params)
    undistortion_map(params.ir)
    raw_pixel_coordinates(params.ir)
    color_rays(params.ir, params.color)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(address)
    listener.listen(1)
    listener.settimeout(1.0)
    parent = os.getppid()
    Path(address).with_name("ready").touch()
    while os.getppid() == parent:  # the test process is gone: so is the server
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        with conn:
            conn.settimeout(None)
            request = json.loads(conn.makefile("r").readline())
            renders, scenes = len(SHARED_RENDERS), len(SHARED_SCENES)
            pid = os.fork()
            if pid == 0:
                listener.close()
                _child(request, conn, address)
            conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            _, status, usage = os.wait4(pid, 0)
            conn.sendall(json.dumps({"returncode": _returncode(status),
                                     "cpu_s": usage.ru_utime + usage.ru_stime,
                                     "renders": renders, "scenes": scenes}).encode()
                         + b"\n")
        _keep_renders(Path(address).with_name(f"renders-{pid}"))


def _keep_renders(handed_back: Path) -> None:
    """Keep the renders and scenes a child handed back (pure arrays: no thread, no Open3D
    scene)."""
    if not handed_back.is_file():
        return
    from drivers.sim.kinect_sim import SHARED_RENDERS
    from drivers.sim.scene_cache import SHARED_SCENES

    try:
        with handed_back.open("rb") as f:
            renders, scenes = pickle.load(f)
    except (OSError, EOFError, pickle.UnpicklingError) as exc:  # the next runs render again
        sys.stderr.write(f"renders of {handed_back.name} not kept: {exc}\n")
        renders, scenes = [], []
    handed_back.unlink(missing_ok=True)
    for key, render in renders:
        SHARED_RENDERS.put(key, render, render.arrays())
    for key, scene in scenes:
        SHARED_SCENES.put(key, scene)


def _hand_back_renders(address: str, inherited: set[object]) -> None:
    """Write the renders and scenes this child made for the server (atomically: it reads
    the file only once the child has exited, but a child killed while writing leaves no
    file)."""
    from drivers.sim.kinect_sim import SHARED_RENDERS
    from drivers.sim.scene_cache import SHARED_SCENES

    renders = [(k, v) for k, v in SHARED_RENDERS.items() if k not in inherited]
    scenes = [(k, v) for k, v in SHARED_SCENES.items() if ("scene", k) not in inherited]
    if not renders and not scenes:
        return
    final = Path(address).with_name(f"renders-{os.getpid()}")
    partial = final.with_suffix(".partial")
    with partial.open("wb") as f:
        pickle.dump((renders, scenes), f, protocol=pickle.HIGHEST_PROTOCOL)
    partial.rename(final)


def _returncode(status: int) -> int:
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


def _child(request: dict, conn: socket.socket, address: str) -> None:
    """Become `station ARGS` and exit as the interpreter would at its end."""
    code = 1
    try:
        from drivers.sim.kinect_sim import SHARED_RENDERS
        from drivers.sim.scene_cache import SHARED_SCENES

        inherited = {k for k, _ in SHARED_RENDERS.items()}
        inherited |= {("scene", k) for k, _ in SHARED_SCENES.items()}
        conn.close()
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        os.dup2(os.open(request["stdout"], flags, 0o644), 1)
        os.dup2(os.open(request["stderr"], flags, 0o644), 2)
        # A fresh interpreter's signal dispositions (the server's are the same, but say so).
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for sig in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, signal.SIG_DFL)
        sys.argv = ["station", *request["args"]]
        from station.cli.app import main

        try:
            main()  # as the installed script calls it: the arguments from sys.argv
            code = 0
        except SystemExit as exc:
            code = _exit_status(exc.code)
        except KeyboardInterrupt:
            # An uncaught Ctrl-C: the interpreter prints it and dies of SIGINT.
            traceback.print_exc()
            _finish(address, inherited)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGINT)
        except BaseException:
            traceback.print_exc()
            code = 1
        _finish(address, inherited)
    finally:
        os._exit(code)


def _exit_status(code: object) -> int:
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    sys.stderr.write(f"{code}\n")
    return 1


def _finish(address: str, inherited: set[object]) -> None:
    """What the interpreter does at its end: join non-daemon threads, run atexit, flush;
    then the renders go back to the server."""
    threading._shutdown()  # type: ignore[attr-defined]
    atexit._run_exitfuncs()
    with contextlib.suppress(OSError, pickle.PicklingError):
        _hand_back_renders(address, inherited)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()


if __name__ == "__main__":
    _serve(sys.argv[1])
