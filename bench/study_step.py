"""Study of DPSORK's RK4 step size h (eq. 20), which the paper does not give.

For each h, runs DPSORK (Table 1 settings) on the benchmark cases with several seeds and
prints the median and range of the final elite MSE, beside plain PSO (eq. 18) as the
reference measured in the same process. The suite's default h (tilt_optimizer.run.
DEFAULT_STEP) was chosen from this table; see docs/method.md.

    python bench/study_step.py [--seeds 5] [--steps 0.25,0.5,1,1.5,2,2.5,3] [--json]
"""
import argparse
import json
import time

import numpy as np

from tilt_optimizer.cases import get_case
from tilt_optimizer.dpsork import dpsork, pso
from tilt_optimizer.pattern import PatternProblem


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", default="0.25,0.5,1,1.5,2,2.5,3")
    ap.add_argument("--cases", default="peaks20,vanderpol")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    steps = [float(s) for s in args.steps.split(",")]
    out = {}
    for name in args.cases.split(","):
        case = get_case(name)
        prob = PatternProblem(case.plant(), case.n_samples, case.grid_shape)
        rows = {}
        for label, runner in [("pso", None)] + [(f"h={h:g}", h) for h in steps]:
            finals = []
            t0 = time.perf_counter()
            for s in range(args.seeds):
                if runner is None:
                    r = pso(prob, prob.particle_bounds, seed=s)
                else:
                    r = dpsork(prob, prob.particle_bounds, step=runner, seed=s)
                finals.append(r.fun)
            finals = np.array(finals)
            rows[label] = {"median": float(np.median(finals)), "min": float(finals.min()),
                           "max": float(finals.max()), "s_per_run": (time.perf_counter() - t0) / args.seeds}
            if not args.json:
                ref = rows["pso"]["median"]
                print(f"{name:10s} {label:8s} median {rows[label]['median']:.3e}  [{finals.min():.3e}, "
                      f"{finals.max():.3e}]  median/PSO {rows[label]['median'] / ref:6.2f}  "
                      f"{rows[label]['s_per_run']:.2f} s/run", flush=True)
        out[name] = rows
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
