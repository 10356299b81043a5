"""PNG figures of a run (matplotlib, Agg): what a person would rather look at than read.

* ``field.png``      -- true field beside the optimized and the random network's (per output);
* ``error_map.png``  -- squared-error maps of the optimized and the random network;
* ``convergence.png``-- elite MSE per generation (DPSORK, PSO, then their polish) against the fixed designs;
* ``pattern.png``    -- the optimized (and a random) sample pattern over the true field;
* ``time_response.png``, ``phase_portrait.png`` -- where the case has a time response.

With more than two inputs the maps show the plane of the first two inputs with the others
at the middle of their grid. Where the fitness validates on a Sobol set (not a tensor
grid), the plane is evaluated apart: the true field once and each network's prediction.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_run_figures"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plane(problem, values) -> np.ndarray:
    """(G, k) grid values -> (n0, n1, k) on the plane of the first two inputs. ``values``
    is the grid truth or a PatternScore (its grid prediction); with a Sobol validation set
    (``problem.validation != "grid"``) the plane is evaluated (truth) or predicted."""
    if problem.validation != "grid":
        pts = _plane_points(problem)
        n0, n1 = len(problem.grid_axes[0]), len(problem.grid_axes[1])
        if values is problem.grid_truth:
            cache = problem.__dict__.setdefault("_plane_truth", {})
            if "y" not in cache:
                cache["y"] = problem.plant.evaluate(pts)
            out = cache["y"]
        else:
            out = values.network.predict(pts)
        return out.reshape(n0, n1, -1)
    values = values if isinstance(values, np.ndarray) else values.grid_prediction
    shape = problem.grid_shape
    arr = values.reshape(*shape, values.shape[-1])
    while arr.ndim > 3:
        arr = arr.take(arr.shape[2] // 2, axis=2)
    return arr


def _plane_points(problem) -> np.ndarray:
    """The points of the first two inputs' plane (the others at the middle of their grid axis)."""
    mesh = np.meshgrid(problem.grid_axes[0], problem.grid_axes[1], indexing="ij")
    pts = np.empty((mesh[0].size, problem.d))
    pts[:, 0], pts[:, 1] = mesh[0].ravel(), mesh[1].ravel()
    for i in range(2, problem.d):
        ax = problem.grid_axes[i]
        pts[:, i] = ax[len(ax) // 2]
    return pts


def _label(v) -> str:
    return f"{v.name} [{v.unit}]" if v.unit not in ("", "-") else v.name


def write_run_figures(run_dir, case, problem, scores: dict, report: dict, sim: dict | None,
                      written: list | None = None) -> list[str]:
    """Draw the run's figures into ``run_dir``; the names written so far are appended to
    ``written`` as each file is saved (so a caller still knows them if a later one fails)."""
    plt = _plt()
    run_dir = Path(run_dir)
    plant = problem.plant
    written = [] if written is None else written
    if problem.d < 2:
        return written
    ax0, ax1 = problem.grid_axes[0], problem.grid_axes[1]
    X0, X1 = np.meshgrid(ax0, ax1, indexing="ij")
    truth = _plane(problem, problem.grid_truth)
    nets = [("optimized", "optimized pattern")] + ([("random", "random pattern (median draw)")]
                                                   if "random" in scores else [])
    xlab, ylab = _label(plant.inputs[0]), _label(plant.inputs[1])

    # field.png
    k = problem.k
    fig, axes = plt.subplots(k, 1 + len(nets), figsize=(4.6 * (1 + len(nets)), 3.9 * k), squeeze=False, layout="constrained")
    for o in range(k):
        lo, hi = float(truth[..., o].min()), float(truth[..., o].max())
        levels = np.linspace(lo, hi, 21) if hi > lo else 21
        panels = [("true field", truth[..., o], None)] + [
            (title, _plane(problem, scores[key])[..., o], scores[key]) for key, title in nets]
        for c, (title, val, sc) in enumerate(panels):
            ax = axes[o, c]
            cs = ax.contourf(X0, X1, np.clip(val, lo, hi), levels=levels, cmap="viridis", extend="both")
            if sc is not None:
                ax.plot(sc.pattern[:, 0], sc.pattern[:, 1], "o", mfc="white", mec="k", ms=5)
                title = f"{title}\nMSE {sc.mse:.2e}"
            ax.set_title(f"{plant.outputs[o].name}: {title}", fontsize=9)
            ax.set_xlabel(xlab)
            ax.set_ylabel(ylab)
            fig.colorbar(cs, ax=ax)
    fig.suptitle(f"{case.name}: true field and network predictions (N = {problem.n_samples})")
    fig.savefig(run_dir / "field.png", dpi=90)
    plt.close(fig)
    written.append("field.png")

    # error_map.png
    ses = [(title, np.sum((_plane(problem, scores[key]) - truth) ** 2, axis=-1), scores[key])
           for key, title in nets]
    vmax = max(float(se.max()) for _, se, _ in ses)
    vmin = max(vmax * 1e-8, min(float(se[se > 0].min()) if (se > 0).any() else vmax for _, se, _ in ses))
    if not (np.isfinite(vmax) and vmax > 1e-280):  # a field fitted to rounding (constant, or tiny): no scale
        vmin, vmax = 1e-300, 1e-280
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, len(ses), figsize=(5 * len(ses), 4.2), squeeze=False, layout="constrained")
    for c, (title, se, sc) in enumerate(ses):
        ax = axes[0, c]
        im = ax.pcolormesh(X0, X1, np.maximum(se, vmin), norm=LogNorm(vmin=vmin, vmax=vmax), cmap="magma",
                           shading="auto")
        ax.plot(sc.pattern[:, 0], sc.pattern[:, 1], "o", mfc="none", mec="c", ms=5)
        ax.set_title(f"squared error, {title}\nMSE {sc.mse:.2e}", fontsize=9)
        ax.set_xlabel(xlab)
        ax.set_ylabel(ylab)
        fig.colorbar(im, ax=ax)
    fig.savefig(run_dir / "error_map.png", dpi=90)
    plt.close(fig)
    written.append("error_map.png")

    # convergence.png
    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    gens = np.arange(1, len(report["optimized"]["elite_mse"]) + 1)
    method = {"dpsork": "DPSORK", "pso": "PSO", "de": "DE"}.get(report.get("method"), "DPSORK")
    elite = np.asarray(report["optimized"]["elite_mse"], dtype=float)
    # a field fitted to rounding (MSE 0): a log axis would have nothing to show
    plot = ax.semilogy if np.any(elite > 0) else ax.plot
    line, = plot(gens, report["optimized"]["elite_mse"], lw=2, label=f"{method} elite")
    b = report.get("baselines", {})
    traces = [(report.get("polish"), line.get_color(), f"{method}: CMA-ES polish")]
    if "pso" in b:
        pso_line, = plot(np.arange(1, len(b["pso"]["elite_mse"]) + 1), b["pso"]["elite_mse"], lw=1.5,
                         label="PSO (eq. 18) elite")
        traces.append((b["pso"].get("polish"), pso_line.get_color(), "PSO: CMA-ES polish"))
    for pol, color, label in traces:  # the polish's generations after the swarm's (same evaluations each)
        if pol and pol.get("generations"):
            steps = np.asarray(pol["elite_mse"], dtype=float)
            plot(len(gens) + np.arange(len(steps)), steps, ls="--", color=color, lw=1.5, label=label)
    x_end = len(gens) + max((len(p["elite_mse"]) - 1 for p, _, _ in traces if p and p.get("generations")), default=0)
    styles = {"random mean": ("random", "mse_mean", "--"), "random median": ("random", "mse_median", ":"),
              "Latin hypercube": ("lhs", "mse", "-."), "Sobol": ("sobol", "mse", (0, (5, 1)))}
    for name, (key, field, ls) in styles.items():
        if key in b:
            ax.axhline(b[key][field], ls=ls, color="gray", lw=1)
            ax.text(x_end * 1.01, b[key][field], f" {name}", va="center", fontsize=8, color="gray")
    ax.set_xlim(1, x_end * 1.3)  # room for the baselines' labels at the right
    ax.set_xlabel("generation")
    ax.set_ylabel("grid MSE (sum over outputs)")
    ax.set_title(f"{case.name}: elite convergence")
    ax.legend(loc="lower left", fontsize=8)
    fig.savefig(run_dir / "convergence.png", dpi=90)
    plt.close(fig)
    written.append("convergence.png")

    # pattern.png
    fig, ax = plt.subplots(figsize=(6, 4.8), layout="constrained")
    cs = ax.contourf(X0, X1, truth[..., 0], levels=21, cmap="Greys", alpha=0.8)
    fig.colorbar(cs, ax=ax, label=_label(plant.outputs[0]))
    ax.plot(*scores["optimized"].pattern[:, :2].T, "o", color="tab:green", mec="k", label="optimized")
    if "random" in scores:
        ax.plot(*scores["random"].pattern[:, :2].T, "x", color="tab:red", label="random (median draw)")
    ax.set_xlabel(xlab)
    ax.set_ylabel(ylab)
    ax.set_title(f"{case.name}: sample patterns over the true field")
    ax.legend(fontsize=8, loc="upper right")
    fig.savefig(run_dir / "pattern.png", dpi=90)
    plt.close(fig)
    written.append("pattern.png")

    if sim is not None:
        labels = [k for k in sim if k not in ("t_s", "rms_error")]
        styles = {"true": ("k", "-"), "optimized": ("tab:green", "--"), "random": ("tab:red", ":")}
        n = plant.input_dim
        fig, axes = plt.subplots(n, 1, figsize=(7, 2.6 * n), sharex=True, squeeze=False, layout="constrained")
        for j in range(n):
            for lab in labels:
                col, ls = styles.get(lab, (None, "-"))
                axes[j, 0].plot(sim["t_s"], sim[lab][:, j], color=col, ls=ls, label=lab)
            axes[j, 0].set_ylabel(_label(plant.inputs[j]))
            ref = sim["true"][:, j]
            pad = 0.5 * (np.nanmax(ref) - np.nanmin(ref)) + 1e-9
            axes[j, 0].set_ylim(np.nanmin(ref) - pad, np.nanmax(ref) + pad)  # a diverging net leaves the frame
        axes[0, 0].legend(fontsize=8)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"{case.name}: time response (RK4, {case.simulation['dt_s']} s)")
        fig.savefig(run_dir / "time_response.png", dpi=90)
        plt.close(fig)
        written.append("time_response.png")
        if n == 2:
            fig, ax = plt.subplots(figsize=(5.2, 5), layout="constrained")
            for lab in labels:
                col, ls = styles.get(lab, (None, "-"))
                ax.plot(sim[lab][:, 0], sim[lab][:, 1], color=col, ls=ls, label=lab)
            ax.set_xlabel(_label(plant.inputs[0]))
            ax.set_ylabel(_label(plant.inputs[1]))
            ax.set_title(f"{case.name}: phase portrait")
            ax.set_aspect("equal", adjustable="datalim")
            ax.legend(fontsize=8)
            fig.savefig(run_dir / "phase_portrait.png", dpi=90)
            plt.close(fig)
            written.append("phase_portrait.png")
    return written
