#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the main job: the ROS 2 node suite (model,
# optimizer and surrogate nodes as separate processes) through the launcher on the
# paper's early-conversion XV-15 case. Extra arguments replace the default job, e.g.
#   scripts/run.sh optimize peaks20 --seed 1
set -euo pipefail
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$REPO/scripts/setup.sh"
source "$REPO/scripts/env.sh"
cd "$REPO"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
if [ $# -eq 0 ]; then
  set -- launch "${TILT_MAIN_CASE:-xv15-early}" --seed 1
fi
exec tiltrotor "$@"
