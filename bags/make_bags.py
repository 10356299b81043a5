"""Re-make the committed run records in bags/ (small recorded runs the tests replay).

    python bags/make_bags.py            # from the repository root, packages on PYTHONPATH

Each bag is the run.mcap of exactly this command (one run folder per bag, in a temporary
folder; only run.mcap is kept):

    tiltrotor optimize peaks20   --seed 1 --generations 20 --particles 10 --width rule --polish 0 --no-figures --quiet
    tiltrotor optimize vanderpol --seed 1 --generations 20 --particles 10 --random-draws 10 --width rule \
                                 --polish 0 --no-figures --quiet

(``--width rule --polish 0``: the settings the bags were made with, the defaults before
the learned widths of issue 10 and the polish of session 9; given explicitly, so the
script still makes the same bags under today's defaults.)
(10 particles instead of Table 1's 20 keep each file under 1 MB: a record holds every
generation's swarm state and model batch.) tests/test_bag_cli.py replays them: a change of
the model or the network code that alters the recorded numbers fails there. After an
intended change of results, run this script again and commit the new bags.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

BAGS = {
    "peaks20_seed1_g20.mcap": ["peaks20", "--seed", "1", "--generations", "20", "--particles", "10",
                               "--width", "rule", "--polish", "0"],
    "vanderpol_seed1_g20.mcap": ["vanderpol", "--seed", "1", "--generations", "20", "--particles", "10",
                                 "--random-draws", "10", "--width", "rule", "--polish", "0"],
}
LIMIT = 1_000_000


def main() -> int:
    for name, args in BAGS.items():
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            cmd = [sys.executable, "-m", "tilt_optimizer.cli", "optimize", *args, "--no-figures", "--quiet",
                   "--out", str(out)]
            print(" ".join(["tiltrotor", *cmd[3:]]))
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            shutil.copyfile(out / "run.mcap", HERE / name)
        size = (HERE / name).stat().st_size
        print(f"  -> bags/{name}: {size} bytes")
        if size > LIMIT:
            print(f"  warning: over {LIMIT} bytes", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
