#!/usr/bin/env bash
# One run of the cabrig node graph, every node its own process, recorded to a bag (see --help).
# A thin wrapper: the launcher is cabrig_study.launch (Python); this sets up the environment.
set -uo pipefail
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# shellcheck source=scripts/env.sh
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" || exit 1
cabrig_clean_shm  # stale Fast DDS shared memory of killed runs (live processes' stays)
exec python -m cabrig_study.launch "$@"
