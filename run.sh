#!/usr/bin/env bash
# The main job: the comparison study with the thesis through the real node graph (see --help).
#   ./run.sh            default study (both roads, passive + the best preset of each control system)
#   ./run.sh --full     the thesis's whole matrix (Cases 1-6)
# Bags go to bags/<study>/, the report (markdown, JSON, PNG) to bags/<study>/report/.
set -euo pipefail
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# shellcheck source=scripts/env.sh
source "$(dirname "$0")/scripts/env.sh"
cd "$CABRIG_ROOT"
cabrig_clean_shm  # once for the whole study (its rig.sh runs then skip it)
exec cabrig_study "$@"
