"""One optimization run of a case, end to end: the embedded (ROS-free) path.

``run_case`` is what ``tiltrotor optimize`` and the optimizer node both call; the ROS path
only swaps the in-process plant for a model-service client (``model=``), so both give the
same numbers for the same seed.
"""
from __future__ import annotations

import contextlib
import csv
import os
import platform
import shutil
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from tilt_model.plant import Plant
from tilt_msgs_py.jsonutil import dumps
from tilt_msgs_py.record import RecordError

from tilt_optimizer import __version__
from tilt_optimizer.core.baselines import (mse_ratio, network_info, polished_score, pso_baseline, qmc_baseline, r2,
                                          random_draws, random_summary)
from tilt_optimizer.experiments.cases import Case
from tilt_optimizer.core.de import de
from tilt_optimizer.core.dpsork import DEFAULT_STEP, dpsork, pso
from tilt_optimizer.core.pattern import NetworkSettings, PatternProblem
from tilt_optimizer.core.simulate import rk4, rms_error

from .settings import RunOutput, RunResult, RunSettings

__all__ = ["run_case", "RunFolderError", "prepare_run_dir", "progress_printer", "run_files", "write_atomic",
           "DEFAULT_STEP", "make_problem", "blas_threads", "default_workers"]


def make_problem(case: Case, plant: Plant, n_samples: int, width: str) -> tuple[NetworkSettings, PatternProblem]:
    """The network settings and the pattern problem of a case at N samples and a width
    method: the rule's spread (or the case's) as the centre of the width selection, and
    the case's validation set (its Sobol set where ``case.validation`` names one, else
    PatternProblem's "auto" on the case's grid)."""
    network = NetworkSettings.rule(n_samples, plant.input_dim, spread=case.spread, max_neurons=case.max_neurons,
                                   width=width)
    v = case.validation or {}
    kw = {}
    if v.get("kind") == "sobol":
        kw = {"validation": "sobol", "n_validation": int(v["points"]), "validation_seed": int(v["seed"])}
    return network, PatternProblem(plant, n_samples, case.grid_shape, network=network,
                                   output_weights=case.output_weights, **kw)


def blas_threads(n: int = 1):
    """A context that runs the BLAS (OpenBLAS, MKL) on ``n`` threads: the run's linear
    algebra is many small batched products and solves, which threads only slow down (on a
    loaded 2-core machine a batched 20 x 100 x 100 solve took 0.8 s on the default threads
    and 1.5 ms on one); the numbers are the same (checked: identical fitness values).
    Uses ``threadpoolctl`` (requirements.txt) where installed, else changes nothing."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional: the run is the same, only slower on a loaded machine
        return contextlib.nullcontext()
    return threadpool_limits(limits=n, user_api="blas")


class RunFolderError(RuntimeError):
    """The run folder exists and holds files, and ``force`` was not given."""


def prepare_run_dir(out_dir, *, force: bool = False, command: str = "tiltrotor optimize",
                    what: str = "run folder", resumable: bool = True) -> Path:
    """Make the output folder; one that holds files only with ``force`` (``command`` and
    ``what`` name the command and the folder in the refusal; ``resumable``: the command
    can --resume a run record found there)."""
    path = Path(out_dir)
    if path.exists():
        if not path.is_dir():
            raise RunFolderError(f"{path} exists and is not a folder")
        if any(path.iterdir()) and not force:
            rec = path / "run.mcap"  # an empty one (a run stopped in its first second) has nothing to resume
            hint = (f"; it holds a run record: continue or finish that run with {command} --resume {path}, "
                    if resumable and rec.exists() and rec.stat().st_size > 0 else "; ")
            raise RunFolderError(f"{what} {path} already holds files{hint}give another folder, or overwrite "
                                 f"them with {command} --force")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _default_run_dir(case_name: str, seed) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{case_name}_seed{seed}_{stamp}"


def _write_pattern_csv(path: Path, plant: Plant, pattern: np.ndarray, targets: np.ndarray) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{v.name} [{v.unit}]" for v in plant.inputs] + [f"{v.name} [{v.unit}]" for v in plant.outputs])
        for x, y in zip(pattern, targets):
            w.writerow([repr(float(a)) for a in x] + [repr(float(b)) for b in y])


def _time_response(case: Case, plant: Plant, networks: dict) -> dict:
    sim = case.simulation
    true_f = lambda x, t: plant.evaluate(x, check_bounds=False)  # noqa: E731
    t, x_true = rk4(true_f, sim["x0"], sim["dt_s"], sim["t_end_s"])
    out = {"t_s": t, "true": x_true}
    rms = {}
    for label, net in networks.items():
        _, x_net = rk4(lambda x, tt, n=net: n.predict(x), sim["x0"], sim["dt_s"], sim["t_end_s"])
        out[label] = x_net
        rms[label] = {name: float(v) for name, v in zip(plant.input_names, rms_error(x_true, x_net))}
    out["rms_error"] = rms
    return out


def run_case(settings: RunSettings, output: RunOutput | None = None, *, model: Plant | None = None,
             progress: Callable[[int, dict], None] | None = None, recorder=None, resumed=None) -> RunResult:
    """Optimize the sample pattern of ``settings.case`` with DPSORK and compare with the baselines.

    Parameters
    ----------
    settings : RunSettings
        What decides the numbers (:meth:`RunSettings.resolve`); the master seed gives the
        optimizer, random draws, LHS, Sobol and PSO independent spawned streams, so the
        same settings give the same numbers.
    output : RunOutput, optional
        Where and what to write (default: a new ``runs/<case>_seed<S>_<time>`` folder with
        the record, the files and the figures), and on how many threads
        (``output.workers``, see :class:`RunOutput`).
    model : Plant, optional
        Where true values come from (default: the case's in-process plant). A ROS model
        client goes here; it must have the case plant's inputs and outputs.
    progress : callable, optional
        ``progress(generation, info)`` after every generation.
    recorder : optional
        An object with ``config(dict)``, ``wrap_plant(plant)``, ``generation(gen, info)``,
        ``result(report, scores=, problem=)`` and ``close()``; by default (``output.record``)
        :class:`tilt_optimizer.run.recorder.RunRecorder` writes ``run.mcap`` in the folder.
    resumed : Resumed, optional
        From :func:`tilt_optimizer.run.resume.load_resume`: continue a run that was cut
        short (use :func:`tilt_optimizer.run.resume.resume_run`, which also checks it).

    Returns
    -------
    RunResult, whose ``to_dict()`` is the report (``report.json``).
    """
    output = output or RunOutput()
    case = settings.case
    plant = model if model is not None else case.plant()
    settings.check(plant.input_dim, plant.output_dim)  # everything cheap is checked before a run folder exists
    run_dir = None
    made_dir = was_empty = False
    keep = ("run.mcap",) if recorder is not None else ()  # the file a caller's recorder has open
    if output.write:
        target = Path(output.folder or _default_run_dir(case.name, settings.seed))
        made_dir = not target.exists()
        was_empty = target.is_dir() and not any(target.iterdir())
        run_dir = prepare_run_dir(target, force=output.force)
        if not (made_dir or was_empty) and resumed is None:
            # --force into a folder holding an earlier run: its files go first, so the folder
            # never holds one run's report beside another's network or record, even when
            # this run fails (files the suite does not write are kept; so is run.mcap when
            # the caller's own recorder has it open already)
            _remove_run_files(run_dir, keep=keep)
        if recorder is None and output.record:
            from .recorder import RunRecorder

            recorder = RunRecorder(run_dir / "run.mcap", resumed=resumed)
    generations = _Generations(recorder, progress)
    try:
        with blas_threads(1):
            return _run(settings, output, plant, recorder, run_dir, model=model, resumed=resumed,
                        on_generation=generations,
                        workers=default_workers(model) if output.workers is None else int(output.workers))
    except BaseException:
        failed_early = generations.last == 0  # no new generation was recorded
        if recorder is not None:
            if resumed is not None and failed_early and hasattr(recorder, "abandon"):
                recorder.abandon()  # the record is back as it was before this attempt
            else:
                recorder.close()
        # What this call wrote into a new or empty folder, for a run that failed before its
        # first generation (bad input, a plant that cannot answer), is removed so that the
        # corrected command is not refused; a run that recorded progress keeps everything.
        if run_dir is not None and failed_early and resumed is None:
            if made_dir:
                shutil.rmtree(run_dir, ignore_errors=True)
            elif was_empty:
                for child in run_dir.iterdir():
                    shutil.rmtree(child, ignore_errors=True) if child.is_dir() else child.unlink()
            else:  # a --force run: the earlier run's files were removed; so are this one's
                _remove_run_files(run_dir, keep=keep)
        raise


class _Generations:
    """Called after every generation: the recorder, then the user's ``progress``; keeps the
    last generation this call ran (0: none, so a failure leaves nothing behind)."""

    def __init__(self, recorder, progress):
        self.recorder, self.progress, self.last = recorder, progress, 0

    def __call__(self, generation: int, info: dict) -> None:
        self.last = generation
        if self.recorder is not None:
            self.recorder.generation(generation, info)
        if self.progress is not None:
            self.progress(generation, info)


def default_workers(model=None) -> int:
    """Threads a run uses by default: 2 where this process may use two or more cores and
    the plant is the case's in-process one; 1 with any ``model`` (a ROS model client, or a
    plant of the caller's, is called from one thread)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return 1 if model is not None or cores < 2 else 2


class _Cancelled(Exception):
    """The run stopped (an error or an interrupt in the optimizer's thread)."""


def _baseline_tasks(problem, settings, streams, stop):
    """The baselines as independent tasks, each with its own spawned stream (PSO; the
    random draws in two halves, drawn up front; LHS and Sobol), in the order a helper
    thread takes them, and each on its own copy of ``problem`` (:meth:`PatternProblem.clone`:
    the same plant, validation and test sets, counters of its own; a recorded run gives
    each copy a :class:`~tilt_optimizer.run.recorder.DeferredPlant`, flushed in task order
    by :func:`_flush_records`). Each task returns ``{part: value}``; :func:`_baseline_report`
    joins them."""
    n_particles, n_generations = settings.particles, settings.generations
    draws = random_draws(problem, settings.random_draws, np.random.default_rng(streams[1]))
    half = (len(draws) + 1) // 2
    copies = []

    def copy():
        twin = problem.clone()
        if hasattr(problem.plant, "deferred"):
            twin.plant = problem.plant.deferred()
        copies.append(twin)
        return twin

    def check():
        if stop.is_set():
            raise _Cancelled()

    def pso_task(prob=copy()):
        out = pso_baseline(prob, n_particles=n_particles, generations=n_generations,
                           seed=np.random.default_rng(streams[4]), callback=lambda _state: stop.is_set(),
                           polish_evals=settings.polish, polish_seed=np.random.default_rng(streams[6]))
        check()
        return {"pso": out}

    def random_part(a, b, prob):
        def task():  # in chunks of 5 draws (the same numbers: each draw's networks are its own)
            parts = []
            for c in range(a, b, 5):
                check()
                parts.append(prob.errors(draws[c:min(b, c + 5)]))
            return {("random", a): (np.concatenate([m for m, _ in parts]) if parts else np.empty(0),
                                    np.concatenate([t for _, t in parts]) if parts else np.empty(0))}
        return task

    def designs_task(prob=copy()):
        out = {}
        for kind, stream in (("lhs", streams[2]), ("sobol", streams[3])):
            check()
            out[kind] = qmc_baseline(prob, kind, np.random.default_rng(stream))
        return out

    tasks = [pso_task, random_part(0, half, copy()), random_part(half, len(draws), copy()), designs_task]
    return tasks, draws, copies


def _flush_records(copies) -> None:
    """The baselines' kept model batches into the record, task by task."""
    for prob in copies:
        if hasattr(prob.plant, "flush"):
            prob.plant.flush()


def _baseline_report(problem, draws, parts: dict) -> dict:
    """``{name: (report part, score)}`` of every baseline from the tasks' results."""
    keys = sorted(k for k in parts if isinstance(k, tuple))
    mse = np.concatenate([parts[k][0] for k in keys])
    test = np.concatenate([parts[k][1] for k in keys])
    return {"random": random_summary(problem, draws, mse, test), "lhs": parts["lhs"], "sobol": parts["sobol"],
            "pso": parts["pso"]}


class _TaskPool:
    """Tasks shared by the optimizer's thread (once it is done) and helper threads: each
    takes the next task not yet started; results by task, errors raised on :meth:`join`.
    ``stop`` (a threading.Event) is set on the first error or interrupt, here or in the
    ``with`` block the pool is used in: no task starts after it, and the running ones end
    at their next check."""

    def __init__(self, tasks, helpers: int, stop):
        self._tasks = list(tasks)
        self._lock = threading.Lock()
        self.stop = stop
        self.results: list = [None] * len(self._tasks)
        self.wall_s: list = [0.0] * len(self._tasks)
        self.errors: list = []
        self._next = 0
        self._threads = [threading.Thread(target=self.work, name=f"tilt-baselines-{i}", daemon=True)
                         for i in range(helpers)]
        for t in self._threads:
            t.start()

    def work(self) -> None:
        while not self.stop.is_set():
            with self._lock:
                i = self._next
                self._next += 1
            if i >= len(self._tasks):
                return
            try:
                t0 = time.perf_counter()
                self.results[i] = self._tasks[i]()
                self.wall_s[i] = time.perf_counter() - t0
            except Exception as exc:  # noqa: BLE001 - raised in the caller's thread by join()
                self.errors.append(exc)
                self.stop.set()
                return
            except BaseException:  # an interrupt (Ctrl-C) in the caller's thread: stop everything now
                self.stop.set()
                raise

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_exc) -> bool:
        if exc_type is not None:
            self.stop.set()  # the helpers end at their next check; nothing waits for them
        return False

    def join(self) -> list:
        """Take the remaining tasks in this thread, wait for the helpers; the results, or
        the first error (then nothing waits for a helper still inside a task)."""
        self.work()
        if not self.errors:
            for t in self._threads:
                t.join()
        if self.errors:
            raise self.errors[0]
        if self.stop.is_set():
            raise _Cancelled()
        return self.results


def _run(settings, output, plant, recorder, run_dir, *, model, resumed, on_generation, workers=1) -> RunResult:
    case, seed, n_samples, n_particles = settings.case, settings.seed, settings.samples, settings.particles
    n_generations, h = settings.generations, settings.rk4_step
    if recorder is not None:
        plant = recorder.wrap_plant(plant)
        if not hasattr(plant, "deferred"):  # a recorder of the caller's: its plant is called from one thread
            workers = 1

    network, problem = make_problem(case, plant, n_samples, settings.width)
    if resumed is not None and settings.method == "de":
        raise RecordError(f"cannot resume from {resumed.path}: a run with --method de (scipy's "
                          f"differential_evolution) cannot continue from a recorded generation; start it again")
    if resumed is not None and resumed.state.positions.shape[1] != problem.dimension:
        raise RecordError(f"cannot resume from {resumed.path}: its swarm state has {resumed.state.positions.shape[1]} "
                          f"coordinates per particle; N = {n_samples} samples of {plant.input_dim} inputs need "
                          f"{problem.dimension}")
    # the optimizer, random draws, LHS, Sobol, PSO, then the two polishes (optimizer, PSO):
    # spawn(7)'s first five children are spawn(5)'s, so runs without a polish are unchanged
    streams = np.random.SeedSequence(seed).spawn(7)
    config = settings.to_dict()  # + what the run derives from the settings
    config.update({
        "network": network.as_dict(),
        "output_weights": problem.output_weights.tolist(),
        "plant": plant.describe(),
        "validation_grid_points": int(problem.grid.shape[0]),
        "validation": problem.validation,
        "test_points": int(problem.test_points.shape[0]),
        "software": _software(settings.polish),
    })
    if recorder is not None:
        recorder.config(config)

    t0 = time.perf_counter()

    pb = problem.particle_bounds
    low, span = pb[:, 0], pb[:, 1] - pb[:, 0]

    def callback(state):
        finite = state.fitness[np.isfinite(state.fitness)]
        info = {
            "elite_mse": state.gbest_f,
            "mean_mse": float(finite.mean()) if finite.size else float("inf"),
            "evaluations": state.generation * n_particles,
            "wall_s": time.perf_counter() - t0,
            "elite_pattern": problem.patterns(low + state.gbest_x * span)[0],
            "state": state,
        }
        on_generation(state.generation, info)
        return False

    common = {"n_particles": n_particles, "max_generations": n_generations, "seed": streams[0], "callback": callback}
    resume_state = resumed.state if resumed is not None else None
    stop = threading.Event()
    pool = None
    if settings.baselines:
        # the baselines get their own copy of the problem (the same validation and test sets
        # and plant; their own counters), so the optimizer's counts do not depend on timing
        base_problem = problem.clone()
        tasks, draws, copies = _baseline_tasks(base_problem, settings, streams, stop)
        pool = _TaskPool(tasks, helpers=min(len(tasks), max(0, workers - 1)), stop=stop)
    with pool if pool is not None else contextlib.nullcontext():  # an error stops the helper threads
        if settings.method == "dpsork":
            result = dpsork(problem, pb, step=h, resume_state=resume_state, **common)
        elif settings.method == "pso":
            result = pso(problem, pb, resume_state=resume_state, **common)
        else:
            result = de(problem, pb, **common)
        if resumed is not None:  # the generations before the interruption, from the record
            result.elite_fun = np.concatenate([resumed.elite_mse, result.elite_fun])
            result.mean_fun = np.concatenate([resumed.mean_mse, result.mean_fun])
        best, polished = polished_score(problem, result.x, result.fun, evals=settings.polish, popsize=n_particles,
                                        seed=np.random.default_rng(streams[5]),
                                        stop=lambda *_: stop.is_set())
        wall_s = time.perf_counter() - t0
        report = {
            "case": case.name,
            "samples": n_samples,
            "seed": seed,
            "particles": n_particles,
            "generations": n_generations,
            "rk4_step": h,
            "method": settings.method,
            "width": settings.width,
            "validation": {"kind": problem.validation, "points": int(problem.grid.shape[0])},
            # "spread" is the chosen width (the rule's is "rule_spread"); see network_info
            "network": dict(network.as_dict(), n_neurons=best.network.n_neurons, rule_spread=network.spread,
                            **network_info(best)),
            "optimized": {
                "mse": best.mse,
                "test_mse": best.test_mse,
                "test_r2": r2(problem, best.test_mse),
                "mse_per_output": dict(zip(plant.output_names, best.mse_per_output)),
                "elite_mse": [float(v) for v in result.elite_fun],
                "mean_mse": [float(v) for v in result.mean_fun],
                "pattern": best.pattern.tolist(),
            },
            "evaluations": int(result.nfev),
            "polish": polished,
            "plant_calls": int(problem.n_plant_calls),
            "plant_points": int(problem.n_plant_points),
            "failed_samples": int(problem.n_failed_samples),
            "wall_s": wall_s,
            "paper": dict(case.paper),
            "assumptions": list(case.assumptions),
            "run_dir": str(run_dir) if run_dir else None,
        }
        scores = {"optimized": best}
        if pool is not None:
            t_join = time.perf_counter()
            parts = {k: v for part in pool.join() for k, v in part.items()}
            t_after = time.perf_counter() - t_join  # the baselines' time past the optimizer's
    if pool is not None:
        _flush_records(copies)
        done = _baseline_report(base_problem, draws, parts)
        (rand, rand_rep), (lhs, lhs_sc), (sob, sob_sc), (ps, ps_sc) = (
            done["random"], done["lhs"], done["sobol"], done["pso"])
        report["baselines"] = {"random": rand, "lhs": lhs, "sobol": sob, "pso": ps}
        report["baselines_wall_s"] = dict(zip(("pso", "random_first_half", "random_second_half", "lhs_sobol"),
                                              pool.wall_s), after_optimizer=t_after)
        report["ratio_random_mean_to_optimized"] = mse_ratio(rand["mse_mean"], best.mse)
        # the same on the test set the optimizer never saw (the fairer ratio)
        report["ratio_random_median_to_optimized_test"] = mse_ratio(rand["test_mse_median"], best.test_mse)
        scores.update(random=rand_rep, lhs=lhs_sc, sobol=sob_sc, pso=ps_sc)
    sim = None
    if case.simulation is not None and model is None:
        nets = {"optimized": best.network}
        if "random" in scores:
            nets["random"] = scores["random"].network
        sim = _time_response(case, plant, nets)
        report["time_response"] = {"x0": case.simulation["x0"], "dt_s": case.simulation["dt_s"],
                                   "t_end_s": case.simulation["t_end_s"], "rms_error": sim["rms_error"]}
    if resumed is not None:
        report["resumed_from_generation"] = int(resumed.state.generation)
    # Every file first, report.json last and atomically, and only then the record's
    # /run_result: a run killed at any point either has its record say "finished" with
    # every file in place, or has a record without the result, which --resume finishes.
    if output.write:
        best.network.save(run_dir / "network.json")
        if "random" in scores:
            scores["random"].network.save(run_dir / "network_random.json")
        _write_pattern_csv(run_dir / "pattern.csv", plant, best.pattern, best.targets)
        if sim is not None:
            _write_time_response(run_dir / "time_response.csv", plant, sim)
        if output.figures:
            from . import figures as figs

            if problem.d < 2:
                report["figure_note"] = "no figures for a plant of one input (the figures are maps over two)"
            report["figures"] = []  # the files written, also when a later one fails
            try:
                figs.write_run_figures(run_dir, case, problem, scores, report, sim, written=report["figures"])
            except Exception as exc:  # noqa: BLE001 - a figure never costs the run its report
                report["figure_error"] = f"{type(exc).__name__}: {exc}"
                sys.stderr.write(f"warning: the figures could not be drawn ({report['figure_error']}); "
                                 f"the run's files and report are written\n")
        write_atomic(run_dir / "report.json", dumps(report, indent=1) + "\n")
    if recorder is not None:
        recorder.result(report, scores=scores, problem=problem, time_response=sim)
        recorder.close()
    return RunResult(report, scores=scores, problem=problem)


def run_files(report: dict) -> list[str]:
    """The files a finished run with this report wrote into its folder (report.json last)."""
    names = ["network.json"]
    if report.get("baselines"):
        names.append("network_random.json")
    names.append("pattern.csv")
    if report.get("time_response"):
        names.append("time_response.csv")
    figures = report.get("figures")
    names += [str(f) for f in figures] if isinstance(figures, list) else []
    return names + ["report.json"]


#: every file a run (and ``tiltrotor simulate`` on its networks) may write into a run folder;
#: with --force, an earlier run's are removed before the new run starts (with the records a
#: resume set aside, run.interrupted*.mcap), so the folder never mixes two runs (old figures
#: or an old run.mcap beside a --no-figures or --no-record run's report, or a failed run's
#: network beside the old report). Files the suite does not write are left alone.
RUN_FILE_NAMES = ("network.json", "network_random.json", "pattern.csv", "time_response.csv", "report.json",
                  "run.mcap", "field.png", "error_map.png", "convergence.png", "pattern.png",
                  "time_response.png", "phase_portrait.png") + tuple(
                      f"{stem}.{ext}" for stem in ("short_period", "ndi") for ext in ("csv", "png", "json", "mcap"))


def _software(polish: int) -> dict:
    """The versions that decide a run's numbers, for /run_config; pycma's where the run
    polishes (imported here, in the run's thread, before a helper thread could import it)."""
    import scipy

    cma = __import__("cma") if polish else None
    return {"tilt_optimizer": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, **({"cma": cma.__version__} if cma else {})}


def _remove_run_files(run_dir: Path, keep=()) -> None:
    for path in [run_dir / name for name in RUN_FILE_NAMES] + sorted(run_dir.glob("run.interrupted*.mcap")):
        if path.is_file() and path.name not in keep:
            path.unlink()


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and
    ``os.replace``: the file is either the old one or the whole new one, never a part."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_time_response(path: Path, plant: Plant, sim: dict) -> None:
    labels = [k for k in sim if k not in ("t_s", "rms_error")]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s"] + [f"{lab}.{n}" for lab in labels for n in plant.input_names])
        for i, t in enumerate(sim["t_s"]):
            w.writerow([f"{t:.4f}"] + [repr(float(sim[lab][i, j])) for lab in labels for j in range(plant.input_dim)])


def progress_printer(total: int, stream=None, every: int | None = None) -> Callable[[int, dict], None]:
    """A progress callback that prints a line every ~5 % of the run to ``stream`` (default:
    ``sys.stderr`` as it is when a line is printed, so a replaced stderr is honoured)."""
    every = every or max(1, total // 20)

    def show(gen: int, info: dict) -> None:
        if gen == 1 or gen % every == 0 or gen == total:
            out = stream if stream is not None else sys.stderr
            out.write(f"  generation {gen:4d}/{total}  elite MSE {info['elite_mse']:.4e}  "
                         f"mean {info['mean_mse']:.3e}  {info['wall_s']:6.2f} s\n")
            out.flush()

    return show
