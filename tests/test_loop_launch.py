"""The loop's launch file and ``tiltrotor fly --processes`` (issue 12 item 5): sim_node,
ndi_controller and surrogate_node as processes fly a short scenario with the in-process
``fly``'s numbers bit for bit (lockstep), and a signal to the launcher leaves no node behind."""
import ast
import importlib.util
import json
import re
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

import yaml  # noqa: E402

import ros_env  # noqa: E402

ros_env.importorskip("tilt_interfaces")
DOMAIN = ros_env.setup(__name__)

from tilt_surrogate import ndi  # noqa: E402
from tilt_surrogate.rbf import RBFNetwork  # noqa: E402
from tilt_surrogate.scenario import scenario_from_dict  # noqa: E402

from tilt_optimizer.app import fly as fly_app  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
from loop_short import SHORT, STEPS  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("loop_launch")
    (d / "short.yaml").write_text(yaml.safe_dump(SHORT))
    trims = ndi.corridor_trims([(45.0, 20.0), (47.0, 23.0), (40.0, 15.0), (52.0, 28.0)])
    ndi.train_loop_network(trims, n_samples=200, max_neurons=80, seed=2).save(d / "net.json")
    ndi.train_loop_network(trims, n_samples=200, max_neurons=80, seed=3, pattern="random").save(d / "rnet.json")
    return d


def _fly_cli(files, out: str, *extra, marker: str = "", timeout: float = 240.0):
    args = [sys.executable, "-m", "tilt_optimizer.cli", "fly", str(files / "short.yaml"), "--network",
            str(files / "net.json"), "--random-network", str(files / "rnet.json"), "--out", str(files / out),
            "--no-figures", "--json", *extra]
    return subprocess.run(args, env=_env(marker), cwd=files, capture_output=True, text=True, timeout=timeout)


# ----------------------------------------------------------------------- the launch file
def _launch_module():
    path = SRC / "tilt_optimizer" / "launch" / "loop.launch.py"
    spec = importlib.util.spec_from_file_location("loop_launch", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # no launch import at module level
    return mod, path


def test_loop_launch_file_declares_documents_and_uses_every_argument(files):
    mod, path = _launch_module()
    declared = [name for name, _, _ in mod.ARGUMENTS]
    assert len(declared) == len(set(declared))
    assert {"scenario", "rate_hz", "mode", "inverse", "surrogate", "network_file", "namespace", "embed_surrogate",
            "command_delay_steps"} <= set(declared)
    assert set(re.findall(r"\b([a-z_]+):=", mod.__doc__)) == set(declared)  # documented
    tree = ast.parse(path.read_text())
    used = {n.slice.value for n in ast.walk(tree) if isinstance(n, ast.Subscript)
            and getattr(n.value, "id", "") == "values" and isinstance(n.slice, ast.Constant)}
    assert used == set(declared)  # every argument reaches the nodes
    configs = {n.args[0].value if n.args and isinstance(n.args[0], ast.Constant) else n.args[0].id
               for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "LaunchConfiguration"}
    assert configs <= set(declared) | {"name"}  # LaunchConfiguration(name) over ARGUMENTS only

    defaults = {name: default for name, default, _ in mod.ARGUMENTS}
    s = mod.node_settings(dict(defaults, scenario=str(files / "short.yaml"), network_file="n.json"))
    assert s["namespace"] == "/loop" and s["surrogate_namespace"] == "/loop/surrogate"
    assert s["surrogate"] == {"network_file": "n.json"}
    assert s["sim"]["mode"] == "lockstep" and s["sim"]["steps"] == STEPS and s["sim"]["rate_hz"] == 50.0
    assert (s["sim"]["airspeed_mps"], s["sim"]["nacelle_deg"], s["sim"]["height_m"]) == (45.0, 20.0, 200.0)
    assert s["controller"]["surrogate"] == "service" and s["controller"]["surrogate_namespace"] == "/loop/surrogate"
    # the nodes declare every parameter the launch file gives them
    for node_file, params in ((SRC / "tilt_model" / "tilt_model" / "sim_node.py", s["sim"]),
                              (SRC / "tilt_surrogate" / "tilt_surrogate" / "ndi_controller.py", s["controller"]),
                              (SRC / "tilt_surrogate" / "tilt_surrogate" / "surrogate_node.py", s["surrogate"])):
        text = node_file.read_text()
        for key in params:
            assert re.search(rf"\(\"{key}\",", text) or f'"{key}"' in text, (node_file.name, key)
    s = mod.node_settings(dict(defaults, scenario=str(files / "short.yaml"), inverse="true", rate_hz="100",
                               embed_surrogate="true", steps="7", command_delay_steps="1"))
    assert s["surrogate"] is None and s["controller"]["surrogate"] == "inprocess"  # the true model: no node
    assert s["sim"]["rate_hz"] == 100.0 and s["sim"]["steps"] == 7 and s["sim"]["command_delay_steps"] == 1
    s = mod.node_settings(dict(defaults, scenario=str(files / "short.yaml"), network_file="n.json",
                               embed_surrogate="true"))
    assert s["surrogate"] is None and s["controller"]["embed_surrogate"] is True
    for bad, match in (({"mode": "warp"}, "mode must be"), ({"embed_surrogate": "maybe"}, "embed_surrogate must be"),
                       ({"steps": "many"}, "steps must be an integer"), ({"network_file": ""}, "network_file is needed"),
                       ({"namespace": "/9x"}, "not a valid ROS namespace"), ({"rate_hz": "-5"}, "rate_hz must be"),
                       ({"inverse": "magic"}, "inverse must be"), ({"executor": "magic"}, "executor must be")):
        with pytest.raises(ValueError, match=match):
            mod.node_settings({**defaults, "scenario": str(files / "short.yaml"), "network_file": "n.json", **bad})


def test_parameter_args_keep_strings_strings():
    from tilt_optimizer.app.fly_processes import parameter_args

    assert parameter_args({"inverse": "true", "rate_hz": 50.0, "steps": 3, "embed_surrogate": False}) == [
        "-p", 'inverse:="true"', "-p", "rate_hz:=50.0", "-p", "steps:=3", "-p", "embed_surrogate:=false"]


# ----------------------------------------------------------------------- fly --processes
def test_fly_through_processes_equals_the_in_process_fly_bit_for_bit(files):
    assert fly_app.main([str(files / "short.yaml"), "--network", str(files / "net.json"), "--random-network",
                         str(files / "rnet.json"), "--out", str(files / "inproc"), "--no-figures", "--quiet"]) == 0
    ref = json.loads((files / "inproc" / "report.json").read_text())
    r = _fly_cli(files, "procs", "--processes")
    assert r.returncode == 0, r.stderr[-3000:]
    rep = json.loads(r.stdout)
    assert rep["steps"] == ref["steps"] == STEPS and rep["deadline_misses"] == 0
    assert rep["rms_tracking_error"] == ref["rms_tracking_error"]  # every label, every axis, exactly
    conv = {k: dict(v) for k, v in rep["conversion"].items()}
    n_rec = conv["network"].pop("recorded_states")
    assert n_rec == rep["launch"]["recorded_states"] and 0 < n_rec <= STEPS + 1
    if n_rec == STEPS + 1:  # the launcher's passive subscriber got every state (it may miss some under load)
        assert conv == ref["conversion"]
    else:
        assert {k: v for k, v in rep["conversion"].items() if k != "network"} == \
            {k: v for k, v in ref["conversion"].items() if k != "network"}
    core = ndi.run_loop(ndi.Guidance(scenario_from_dict(SHORT)), ndi.NetworkInverse(RBFNetwork.load(files / "net.json")))
    assert np.array_equal(np.array(rep["per_controller"]["network"]["final_state"]), core.states[STEPS])
    la = rep["launch"]
    assert la["mode"] == "processes" and la["nodes"] == ["surrogate_node", "ndi_controller", "sim_node"]
    assert la["sim_mode"] == "lockstep"
    assert set(la["exit_codes"]) == set(la["nodes"]) and all(c is not None for c in la["exit_codes"].values())
    assert rep["per_controller"]["network"]["surrogate_call_ms"]["n"] >= STEPS
    from mcap.reader import make_reader

    with open(files / "procs" / "record.mcap", "rb") as fh:  # the process flight is in record.mcap too
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert {"/fly/network/state", "/fly/network/sim_command", "/fly/true_inverse/command"} <= topics
    assert rep["record_messages"] <= ref["record_messages"]  # 101 states + 100 commands per controller
    assert rep == json.loads((files / "procs" / "report.json").read_text())


def test_fly_through_processes_with_the_true_inverse_needs_no_surrogate(files):
    r = _fly_cli(files, "true", "--processes", "--controller", "true", "--only", "--no-record",
                 "--namespace", "/loop_true")
    assert r.returncode == 0, r.stderr[-3000:]
    rep = json.loads(r.stdout)
    assert rep["launch"]["nodes"] == ["ndi_controller", "sim_node"] and rep["launch"]["namespace"] == "/loop_true"
    core = ndi.run_loop(ndi.Guidance(scenario_from_dict(SHORT)), ndi.TrueInverse())
    assert rep["rms_tracking_error"] == {"true_inverse": core.rms_tracking_error()}


def test_fly_with_the_surrogate_in_the_controllers_process_gives_the_core_numbers(files):
    r = _fly_cli(files, "embed", "--processes", "--embed-surrogate", "--only", "--no-record")
    assert r.returncode == 0, r.stderr[-3000:]
    rep = json.loads(r.stdout)
    la = rep["launch"]
    assert la["nodes"] == ["ndi_controller", "sim_node"] and la["embed_surrogate"] is True
    assert la["parameters"]["surrogate"] is None and la["parameters"]["controller"]["surrogate"] == "service"
    assert all(c is not None for c in la["exit_codes"].values())
    core = ndi.run_loop(ndi.Guidance(scenario_from_dict(SHORT)), ndi.NetworkInverse(RBFNetwork.load(files / "net.json")))
    assert rep["rms_tracking_error"] == {"network": core.rms_tracking_error()}  # through the service, in-process
    assert np.array_equal(np.array(rep["per_controller"]["network"]["final_state"]), core.states[STEPS])
    assert rep["per_controller"]["network"]["surrogate_call_ms"]["n"] >= STEPS


def test_fly_process_options_are_checked(files):
    r = _fly_cli(files, "bad1", "--namespace", "/x")
    assert r.returncode == 2 and "--namespace needs --processes" in r.stderr
    r = _fly_cli(files, "bad3", "--embed-surrogate")
    assert r.returncode == 2 and "--embed-surrogate needs --processes" in r.stderr
    r = _fly_cli(files, "bad2", "--processes", "--namespace", "/1x")
    assert r.returncode == 2 and "not a valid ROS namespace" in r.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM])
def test_a_signal_to_fly_processes_stops_every_node(files, sig):
    long = dict(SHORT, name="long", waypoints=[[0, 45, 20], [120, 47, 23]])
    (files / "long.yaml").write_text(yaml.safe_dump(long))
    marker = uuid.uuid4().hex
    err = open(files / "sig.err", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "tilt_optimizer.cli", "fly", str(files / "long.yaml"),
                             "--network", str(files / "net.json"), "--random-network", str(files / "rnet.json"),
                             "--out", str(files / "sig"), "--processes", "--realtime", "--only", "--json"],
                            env=_env(marker), cwd=files, stdout=subprocess.PIPE, stderr=err, text=True)
    try:
        ros_env.signal_stops_every_process(proc, marker, sig, files / "sig.err", "sim_node started",
                                           ready_s=90.0, settle_s=2.0)
        text = (files / "sig.err").read_text()
        assert "stopped: {" in text and "Traceback" not in text, text[-2000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        err.close()


def _env(marker: str = "") -> dict:
    return ros_env.child_env(DOMAIN, marker)


def _marked(marker: str) -> list[int]:
    return ros_env.marked_pids(marker)
