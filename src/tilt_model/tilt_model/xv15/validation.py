"""The XV-15 model against the published figures of reference/xv15-validation.md.

:func:`validate` computes every row of that table with the model "as flown": trims at the
pilot level (pilot.trim_pilot: the mixer, lateral-cyclic programme, governor, flaps
and rpm of the configuration schedule unless the row says otherwise), derivatives of the
pilot-level plant with the cockpit controls held (SCAS off).  Each row gives the
published value, the model's, their ratio (model / published) and whether it is within
15 %; rows with several conditions (e.g. 40 / 58 kt) list both values and take the ratio
furthest from 1; a published range counts a model value inside it as ratio 1 and
otherwise the ratio to the nearer end.  ``tiltrotor validate`` prints it
(tilt_model.cli).

Units as published: kW, 1/s, rad/s^2, deg, m/s; knots converted with 0.514444 m/s.
"""
from __future__ import annotations

import math

import numpy as np

from . import params as P
from .controls import STICK_LON_IN
from .pilot import trim_pilot
from .model import XV15Plant

KT = 0.514444  # m/s per knot
WITHIN = 0.15


def _kt(v):
    return v * KT


_PLANT = None


def _plant():
    global _PLANT
    if _PLANT is None:
        _PLANT = XV15Plant(inputs="pilot")
    return _PLANT


def _derivative(tr, input_name, output_name, h):
    pl = _plant()
    j, k = pl.input_names.index(input_name), pl.output_names.index(output_name)
    X = np.vstack([tr.inputs, tr.inputs])
    X[0, j] += h
    X[1, j] -= h
    res = pl.evaluate_batch(X, check_bounds=False)
    return float((res.outputs[0, k] - res.outputs[1, k]) / (2 * h))


def _trim(V, nac, **kw):
    tr = trim_pilot(V, nac, **kw)
    if not tr.converged:
        raise RuntimeError(tr.message)
    return tr


def pitch_control_power_per_in(V, nac, **kw):
    """d q_dot / d stick_lon at the pilot-level trim, rad/s^2 per inch (forward stick:
    nose down, reported as a magnitude)."""
    return abs(_derivative(_trim(V, nac, **kw), "stick_lon_in", "q_dot", 0.05))


def power_kw(V, nac, **kw):
    return _trim(V, nac, **kw).diagnostics["power_total_kW"]


def flapping_deg(V, nac, **kw):
    return _trim(V, nac, **kw).diagnostics["flapping_deg"]


def attitude_response_deg_per_in(tr, input_name="stick_lon_in", stick_in=1.0, t_s=1.0, dt_s=0.02,
                                 details=False):
    """Pitch attitude change after ``t_s`` seconds of a step of ``stick_in`` inches from the
    trim ``tr``, every other cockpit control held (SCAS off), deg per inch: the nine
    states integrated with RK4 (steps of at most ``dt_s``; 0.05 s to 0.005 s give the same
    to 2e-7 deg), the signed mean (aft step minus forward step) / 2, so nose up for aft
    stick counts positive and a reversed response shows as a negative value.
    ``details``: also the forward and the aft step's own changes, deg per inch."""
    pl = _plant()
    j = pl.input_names.index(input_name)
    X = np.vstack([tr.inputs, tr.inputs])
    X[0, j] += stick_in
    X[1, j] -= stick_in
    n_steps = max(1, math.ceil(t_s / dt_s - 1e-9))
    h = t_s / n_steps

    def f(states):
        Y = X.copy()
        Y[:, :9] = states
        res = pl.evaluate_batch(Y, check_bounds=False)
        if not res.ok.all():
            raise RuntimeError(f"the model did not converge along the {input_name} step response: "
                               f"{[m for m in res.messages if m]}")
        return res.outputs

    x = X[:, :9].copy()
    for _ in range(n_steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    fwd, aft = np.degrees(x[:, 4] - tr.inputs[4]) / stick_in
    mean = float(0.5 * (aft - fwd))
    return (mean, float(fwd), float(aft)) if details else mean


def first_order_attitude_deg(sensitivity, damping, t_s=1.0):
    """Attitude after ``t_s`` of a first-order rate response q' = sensitivity - damping q to
    a unit step from rest (deg): theta = S (M t - 1 + exp(-M t)) / M^2, the reading behind
    Table 8.3.2's "attitude in 1 second" (its series S t^2 / 2 (1 - M t / 3 + (M t)^2 / 12)
    where M t is small)."""
    M, S, t = float(damping), float(sensitivity), float(t_s)
    x = M * t
    if abs(x) < 1e-3:
        return math.degrees(S * t * t / 2.0 * (1.0 - x / 3.0 + x * x / 12.0))
    return math.degrees(S * (x - 1.0 + math.exp(-x)) / M**2)


def damping_for_attitude(sensitivity, attitude_deg, t_s=1.0):
    """The first-order damping (1/s) at which ``sensitivity`` gives ``attitude_deg`` after
    ``t_s`` (:func:`first_order_attitude_deg` solved for M)."""
    from scipy.optimize import brentq

    return float(brentq(lambda M: first_order_attitude_deg(sensitivity, M, t_s) - attitude_deg, 0.0, 50.0))


def _positive_stall(r):
    d = r.diagnostics
    return (not r.converged) or d["alpha_wing_deg"] > d["wing_stall_deg"]


def low_speed_limit(nacelle_deg, flap_deg, v_lo=10.0, v_hi=100.0, step=2.5, refine_mps=0.25):
    """The corridor's low-speed limit: the lowest airspeed from which every level-flight
    speed up to ``v_hi`` trims with the wing below its (positive) stall angle, refined by
    bisection.  (A wing past its negative stall at high speed, with flaps down, is not a
    low-speed limit.)  NaN if even ``v_hi`` does not qualify."""
    from .trim import trim, trim_sweep

    speeds = np.arange(v_lo, v_hi + 1e-9, step)
    res = trim_sweep(nacelle_deg, speeds, flap_deg=flap_deg)
    bad = [r.airspeed_mps for r in res if _positive_stall(r)]
    if not bad:
        return float(speeds[0])
    if max(bad) >= speeds[-1]:
        return math.nan
    a = max(bad)
    b = float(speeds[np.searchsorted(speeds, a, side="right")])
    good = next(r for r in res if r.airspeed_mps == b)
    while b - a > refine_mps:
        mid = 0.5 * (a + b)
        g = good.inputs
        r = trim(mid, nacelle_deg, flap_deg=flap_deg, guess=[g[9], g[12], math.degrees(g[4]), g[10], g[11], g[13]])
        if _positive_stall(r):
            a = mid
        else:
            b, good = mid, r
    return float(b)


def high_speed_limit(nacelle_deg, power_limit_kw, v_lo=60.0, v_hi=140.0, step=2.5):
    """The airspeed where level-flight power reaches ``power_limit_kw`` (linear between
    sweep points); NaN if it is not reached below ``v_hi``."""
    from .trim import trim_sweep

    sw = [r for r in trim_sweep(nacelle_deg, np.arange(v_lo, v_hi + 1e-9, step)) if r.converged]
    Vs = np.array([r.airspeed_mps for r in sw])
    Ps = np.array([r.diagnostics["power_total_kW"] for r in sw])
    above = np.flatnonzero(Ps >= power_limit_kw)
    if above.size == 0 or above[0] == 0:
        return math.nan
    i = above[0]
    return float(Vs[i - 1] + (power_limit_kw - Ps[i - 1]) / (Ps[i] - Ps[i - 1]) * (Vs[i] - Vs[i - 1]))


def _ratio(model, published):
    if isinstance(published, (tuple, list)) and len(published) == 2 and not isinstance(published[0], (list, tuple)):
        lo, hi = published
        if lo <= model <= hi:
            return 1.0
        return model / (lo if model < lo else hi)
    return model / published


def _row(quantity, condition, source, published, model):
    multi = isinstance(model, list)
    pubs = published if multi else [published]
    mods = model if multi else [model]
    ratios = [_ratio(m, p) for m, p in zip(mods, pubs)]
    worst = max(ratios, key=lambda r: abs(math.log(r)) if r > 0 and math.isfinite(r) else math.inf)
    ok = all(math.isfinite(r) and abs(r - 1.0) <= WITHIN for r in ratios)
    rnd = (lambda v: [round(x, 4) for x in v]) if multi else (lambda v: round(v, 4))
    return {"quantity": quantity, "condition": condition, "published": published, "model": rnd(model),
            "ratio": round(worst, 4), "within_15pct": bool(ok), "ratios": [round(r, 4) for r in ratios],
            "source": source, "basis": _basis(source)}


_BASIS = {"TM X-62407": "prediction (1975, before the first flight in 1977)",
          "TM-89428": "flight test, frequency-domain identification",
          "TM-81244": "report figure (1980)"}


def _basis(source):
    """What kind of number the published value is, by its report."""
    for report, basis in _BASIS.items():
        if source.startswith(report):
            return basis
    raise ValueError(f"no basis known for the source {source!r}")


_LIMIT_JOBS = tuple((n, f) for f in (40.0, 0.0) for n in (30.0, 70.0, 90.0))


class _CorridorLimits:
    """The low-speed limits of ``jobs`` ((nacelle, flap) pairs; the table's six by
    default; ``opts`` go to :func:`low_speed_limit`), computed in :meth:`get` (``workers``
    <= 1) or on ``workers`` processes started at once (a ``forkserver`` pool, safe beside
    rclpy's threads) while the caller computes the other rows.  Each limit is the same
    function of its arguments either way.  :meth:`close` (also on an error or Ctrl-C)
    stops the workers at once.  A script that calls this with ``workers`` > 1 must start
    under ``if __name__ == "__main__":``, as for any process pool."""

    def __init__(self, workers, jobs=_LIMIT_JOBS, **opts):
        self.jobs, self.opts, self.pool, self.results = list(jobs), opts, None, None
        if workers > 1:
            import multiprocessing as mp

            self.pool = mp.get_context("forkserver").Pool(min(int(workers), len(self.jobs)))
            self.results = [self.pool.apply_async(low_speed_limit, (n, f), opts) for n, f in self.jobs]

    def get(self):
        if self.pool is None:
            return [low_speed_limit(n, f, **self.opts) for n, f in self.jobs]
        out = []
        for (n, f), r in zip(self.jobs, self.results):
            try:
                out.append(r.get())
            except Exception as exc:
                raise RuntimeError(f"the low-speed limit at nacelle {n:g} deg, flaps {f:g} failed in a worker "
                                   f"process: {type(exc).__name__}: {exc}") from exc
        self.pool.close()
        self.pool.join()
        self.pool = None
        return out

    def close(self):
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None


def validate(callback=None, workers: int = 1) -> dict:
    """Every row of the validation table: {"rows": [...], "summary": {...}}.

    ``callback(row)`` is called after each row and after the supplementary check
    (progress); ``workers`` > 1 computes the six corridor limits (most of the time) on
    that many processes (at most 6), with the same numbers.  ``"rows"`` and ``"summary"``
    are the reference table's 16 rows and nothing else; ``"supplementary"`` holds checks
    from the same sources that the reference does not list (counted in no summary): the
    hover 1-second attitude response of Table 8.3.2, which shows that table's pitch
    damping and 1-second response are not consistent with each other."""
    rows = []

    def add(*a):
        rows.append(_row(*a))
        if callback is not None:
            callback(rows[-1])

    limits = _CorridorLimits(workers)
    try:
        hv = _trim(0.0, 0.0)
        W = P.MASS_KG * P.G_MPS2
        add("hover power, kW at the rotors", "SL, 565 rpm, 13,000 lb", "TM X-62407 Fig 5.4.2, s5.1",
            1316.0, hv.diagnostics["power_total_kW"])
        T = hv.diagnostics["thrust_total_N"]
        add("hover download, % of thrust", "flaps deflected", "TM X-62407 s5.1", 7.0, 100.0 * (T - W) / T)
        d_hover = -_derivative(hv, "q", "q_dot", 0.01)  # pitch damping, 1/s (also the 1-second check's)
        s_hover = abs(_derivative(hv, "stick_lon_in", "q_dot", 0.05))  # rad/s^2 per inch of stick
        add("hover pitch damping -Mq, 1/s", "SCAS off", "TM X-62407 Table 8.3.2", 0.85, d_hover)
        add("hover pitch control power, rad/s^2 (full fore-aft stick)", "SCAS off, +-4.8 in",
            "TM X-62407 Table 8.3.2", 1.68, s_hover * STICK_LON_IN)
        add("hover heave damping Zw, 1/s", "hover", "TM-89428", -0.105, _derivative(hv, "w", "w_dot", 0.1))
        add("power required, helicopter mode, kW", "40 kt / 58 kt", "TM X-62407 Fig 5.4.2",
            [780.0, 631.0], [power_kw(_kt(40), 0.0), power_kw(_kt(58), 0.0)])
        add("power required, mast 60 deg (nacelle 30), kW", "97 kt, flaps 40/25", "TM X-62407 Fig 5.4.2",
            718.0, power_kw(_kt(97), 30.0, flap_deg=40.0))
        add("power required, airplane mode, kW", "458 rpm, 207 kt", "TM X-62407 Figs 5.5.1, 6.2.5",
            870.0, power_kw(_kt(207), 90.0, rpm=458.0, flap_deg=0.0))
        add("power required, airplane mode, kW", "458 rpm, 260 kt", "TM X-62407 Figs 5.5.1, 6.2.5",
            1417.0, power_kw(_kt(260), 90.0, rpm=458.0, flap_deg=0.0))
        add("pitch control power per inch, airplane mode, rad/s^2/in", "458 rpm, flaps up, 194 / 253 kt",
            "TM X-62407 Fig 8.3.2", [2.4, 3.7],
            [pitch_control_power_per_in(_kt(v), 90.0, rpm=458.0, flap_deg=0.0) for v in (194, 253)])
        add("pitch control power per inch, mast 60 deg, rad/s^2/in", "flaps 40/25, 115 / 155 kt",
            "TM X-62407 Fig 8.3.1", [0.60, 0.74],
            [pitch_control_power_per_in(_kt(v), 30.0, flap_deg=40.0) for v in (115, 155)])
        add("trim rotor flapping, mast 60 deg, deg", "100 / 117 / 139 kt", "TM X-62407 Fig 7.3.1",
            [2.4, 1.8, 1.1], [flapping_deg(_kt(v), 30.0) for v in (100, 117, 139)])
        add("trim rotor flapping, helicopter mode, deg", "36 / 100 kt", "TM X-62407 Fig 7.3.1",
            [4.2, 2.0], [flapping_deg(_kt(v), 0.0) for v in (36, 100)])
        lim = limits.get()
        add("conversion corridor low-speed limit, m/s", "mast 60 / 20 / 0 deg, flaps 40/25",
            "TM X-62407 Fig 5.4.1", [31.0, 45.0, 49.0], lim[:3])
        add("conversion corridor low-speed limit, m/s", "mast 60 / 20 / 0 deg, flaps 0",
            "TM-81244 Fig 14", [[47.0, 53.0], [56.0, 63.0], [57.0, 65.0]], lim[3:])
        add("conversion corridor high-speed limit, m/s", "mast 60 deg, cruise torque limit (1,417 kW)",
            "TM X-62407 Fig 5.4.1", 80.0, high_speed_limit(30.0, 1417.0))
        sup = []
        att, fwd, aft = attitude_response_deg_per_in(hv, details=True)
        sup.append(_row("hover pitch attitude in 1 s per inch of fore-aft stick, deg/in", "SCAS off",
                        "TM X-62407 Table 8.3.2", 9.0, att))
        sup[-1]["note"] = (f"not a row of reference/xv15-validation.md: the same table's 1-second response "
                           f"(the model: {fwd:+.2f} deg forward, {aft:+.2f} deg aft per inch). A first-order "
                           f"response with the table's own 0.35 rad/s^2/in and damping 0.85 1/s gives "
                           f"{first_order_attitude_deg(0.35, 0.85):.2f} deg/in, not 9.0; 9.0 needs a damping "
                           f"of {damping_for_attitude(0.35, 9.0):.2f} 1/s. With the model's {s_hover:.3f} "
                           f"rad/s^2/in and {d_hover:.3f} 1/s the first-order value is "
                           f"{first_order_attitude_deg(s_hover, d_hover):.2f} deg/in.")
        if callback is not None:
            callback(sup[-1])
    finally:
        limits.close()
    n_ok = sum(r["within_15pct"] for r in rows)
    worst = max(rows, key=lambda r: abs(math.log(r["ratio"])) if r["ratio"] > 0 and math.isfinite(r["ratio"])
                else math.inf)
    beyond30 = [r["quantity"] + " (" + r["condition"] + ")" for r in rows
                if not (all(math.isfinite(x) and abs(x - 1.0) <= 0.30 for x in r["ratios"]))]
    return {"rows": rows, "summary": {"rows": len(rows), "within_15pct": n_ok, "beyond_30pct": beyond30,
                                      "worst": {"quantity": worst["quantity"], "condition": worst["condition"],
                                                "ratio": worst["ratio"]}},
            "supplementary": sup}


def curves(quick: bool = False, result=None):
    """The model's curves behind the figure: corridor limits by nacelle, power and pitch
    control power by airspeed (pilot-level trims). ``quick``: 3 nacelle angles, 10 m/s
    steps and 2.5 m/s limit refinement instead of 4, 5 and 1 (about 4x fewer trims).
    ``result`` (of :func:`validate`): its corridor rows (nacelle 30 / 70 / 90, refined to
    0.25 m/s) are used instead of computing those limits again."""
    out = {}
    nacs = [0.0, 30.0, 70.0, 90.0] if quick else [0.0, 30.0, 50.0, 70.0, 90.0]
    step, refine = (10.0, 2.5) if quick else (5.0, 1.0)
    known = {}
    if result is not None:
        for r in result["rows"]:
            for flap, cond in ((40.0, "flaps 40/25"), (0.0, "flaps 0")):
                if r["quantity"] == "conversion corridor low-speed limit, m/s" and r["condition"].endswith(cond):
                    known.update({(n, flap): v for n, v in zip((30.0, 70.0, 90.0), r["model"])})

    def limit(n, flap):
        if (n, flap) in known:
            return known[(n, flap)]
        return low_speed_limit(n, flap, step=step / 2, refine_mps=refine)

    out["corridor"] = {"nacelle_deg": nacs[1:],
                       "low_flaps40": [limit(n, 40.0) for n in nacs[1:]],
                       "low_flaps0": [limit(n, 0.0) for n in nacs[1:]]}
    pw = {}
    for label, nac, kw, Vs in (("helicopter", 0.0, {}, np.arange(0.0, 61.0, step)),
                               ("nacelle 30, flaps 40/25", 30.0, {}, np.arange(35.0, 86.0, step)),
                               ("airplane, 458 rpm", 90.0, {}, np.arange(70.0, 141.0, step))):
        pts = []
        for V in Vs:
            tr = trim_pilot(float(V), nac, **kw)
            if tr.converged:
                pcp = abs(_derivative(tr, "stick_lon_in", "q_dot", 0.05))
                pts.append((float(V), tr.diagnostics["power_total_kW"], pcp, tr.diagnostics["flapping_deg"]))
        pw[label] = pts
    out["sweeps"] = pw
    return out


def figure(path, result=None, curve_data=None):
    """PNG with the corridor, power curves and pitch-control-power curves, the published
    points over the model's curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cd = curves(result=result) if curve_data is None else curve_data
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.8))
    ax = axs[0]
    c = cd["corridor"]
    ax.plot(c["low_flaps40"], c["nacelle_deg"], "b-o", label="model low-speed limit, flaps 40/25")
    ax.plot(c["low_flaps0"], c["nacelle_deg"], "c-s", label="model low-speed limit, flaps 0")
    ax.plot([31, 45, 49], [30, 70, 90], "r^", ms=9, label="TM X-62407 Fig 5.4.1 (flaps 40/25)")
    for (lo, hi), n in zip(((47, 53), (56, 63), (57, 65)), (30, 70, 90)):
        ax.plot([lo, hi], [n, n], "m-", lw=4, alpha=0.6)
    ax.plot([], [], "m-", lw=4, alpha=0.6, label="TM-81244 Fig 14")
    ax.plot([80], [30], "kx", ms=10, label="high-speed limit (pub.)")
    ax.set_xlabel("airspeed, m/s")
    ax.set_ylabel("nacelle angle, deg (0 helicopter)")
    ax.set_title("conversion corridor")
    ax.legend(fontsize=7)
    ax = axs[1]
    styles = {"helicopter": "g", "nacelle 30, flaps 40/25": "b", "airplane, 458 rpm": "k"}
    for label, pts in cd["sweeps"].items():
        if pts:
            a = np.array(pts)
            ax.plot(a[:, 0], a[:, 1], styles[label] + "-", label="model, " + label)
    ax.plot([_kt(40), _kt(58)], [780, 631], "go", label="pub. helicopter")
    ax.plot([_kt(97)], [718], "bo", label="pub. mast 60")
    ax.plot([_kt(207), _kt(260)], [870, 1417], "ko", label="pub. airplane")
    ax.plot([0], [1316], "g*", ms=10, label="pub. hover")
    ax.set_xlabel("airspeed, m/s")
    ax.set_ylabel("power required at the rotors, kW")
    ax.set_title("power required, level flight")
    ax.legend(fontsize=7)
    ax = axs[2]
    for label, pts in cd["sweeps"].items():
        if pts:
            a = np.array(pts)
            ax.plot(a[:, 0], a[:, 2], styles[label] + "-", label="model, " + label)
    ax.plot([_kt(194), _kt(253)], [2.4, 3.7], "ko", label="pub. airplane (Fig 8.3.2)")
    ax.plot([_kt(115), _kt(155)], [0.60, 0.74], "bo", label="pub. mast 60 (Fig 8.3.1)")
    ax.plot([0], [1.68 / STICK_LON_IN], "g*", ms=10, label="pub. hover (T 8.3.2)")
    ax.set_xlabel("airspeed, m/s")
    ax.set_ylabel("pitch control power, rad/s^2 per inch")
    ax.set_title("pitch control power (longitudinal stick)")
    ax.legend(fontsize=7)
    if result is not None:
        hs = [r for r in result["rows"] if r["quantity"].startswith("conversion corridor high-speed")]
        if hs and math.isfinite(hs[0]["model"]):
            axs[0].plot([hs[0]["model"]], [30], "b+", ms=12, mew=2, label="model high-speed limit (1,417 kW)")
            axs[0].legend(fontsize=7)
        s = result["summary"]
        fig.suptitle(f"XV-15 model vs published: {s['within_15pct']} of {s['rows']} rows within 15 %")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
