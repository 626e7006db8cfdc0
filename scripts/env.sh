# shellcheck shell=bash
# Source this file: creates/updates the project's virtual environment on first use and sets
# the ROS environment every cabrig script relies on. Safe to source more than once.
#   CABRIG_VENV   where the venv lives (default: <repo>/.venv)
#   PYTHON        interpreter used to create it (default: python3)
#   CABRIG_DDS_PROFILE  loopback (default): Fast DDS uses the shipped profile, every socket on
#                 127.0.0.1 (unless FASTRTPS_DEFAULT_PROFILES_FILE names a profile of your own);
#                 none: no cabrig profile, e.g. to spread nodes over machines (README)
CABRIG_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export CABRIG_ROOT
CABRIG_VENV="${CABRIG_VENV:-$CABRIG_ROOT/.venv}"

# Traffic stays on this machine unless the user says otherwise (and, below, on loopback).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export PYTHONUNBUFFERED=1
export MPLBACKEND="${MPLBACKEND:-Agg}"

# numba's cache (cache=True) is checked against each function's own file only: a kernel that
# inlines or calls one of another module (the engine's closed loop calls cab_plant.kernel) would
# keep a stale compilation after that module changed. The cache directory is therefore keyed on
# the sources of every module with compiled kernels; a new key starts an empty cache (~30 s of
# compilation once) and the old ones are removed.
cabrig_numba_cache() {
  local base="$CABRIG_VENV/numba-cache" key
  key="$(grep -rl --include='*.py' 'njit' "$CABRIG_ROOT/src" | LC_ALL=C sort | xargs cat | cksum | cut -d' ' -f1)"
  export NUMBA_CACHE_DIR="$base/$key"
  if [ ! -d "$NUMBA_CACHE_DIR" ]; then
    rm -rf "$base" && mkdir -p "$NUMBA_CACHE_DIR"
  fi
}
cabrig_numba_cache

cabrig_setup() {
  local stamp="$CABRIG_VENV/.cabrig-installed"
  local want
  want="$(cat "$CABRIG_ROOT/requirements.txt" "$CABRIG_ROOT/constraints.txt" "$CABRIG_ROOT"/src/*/setup.py | cksum)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  echo "cabrig: setting up the virtual environment in $CABRIG_VENV (first use or dependencies changed)" >&2
  if [ ! -x "$CABRIG_VENV/bin/python" ]; then
    "${PYTHON:-python3}" -m venv "$CABRIG_VENV" || return 1
  fi
  local log="$CABRIG_VENV/setup.log" pip=("$CABRIG_VENV/bin/python" -m pip install --disable-pip-version-check)
  local pkgs=()
  for p in "$CABRIG_ROOT"/src/*/; do pkgs+=(-e "$p"); done
  if ! { "${pip[@]}" pip==26.3 setuptools==84.2.1 wheel==0.48.0 &&
         "${pip[@]}" -r "$CABRIG_ROOT/requirements.txt" -c "$CABRIG_ROOT/constraints.txt" &&
         "${pip[@]}" --no-build-isolation --no-deps --config-settings editable_mode=compat "${pkgs[@]}" &&
         "$CABRIG_VENV/bin/python" -m cab_plant.warmup &&
         "$CABRIG_VENV/bin/python" -m cabrig_study.engine.warmup; } >"$log" 2>&1; then
    grep -v '^WARNING: Location' "$log" | tail -n 30 >&2
    echo "cabrig: set-up failed; full log: $log" >&2
    return 1
  fi
  echo "$want" > "$stamp"
}

cabrig_setup || { echo "cabrig: environment set-up failed" >&2; return 1 2>/dev/null || exit 1; }
export VIRTUAL_ENV="$CABRIG_VENV"
export PATH="$CABRIG_VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$CABRIG_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"

# Loopback only by default: the shipped Fast DDS profile (cabrig_common/dds.py has the rules).
_cabrig_dds=$("$CABRIG_VENV/bin/python" -m cabrig_common.dds env) &&
  eval "$_cabrig_dds" ||
  { echo "cabrig: DDS network set-up failed" >&2; return 1 2>/dev/null || exit 1; }
unset _cabrig_dds

# Remove Fast DDS shared-memory files left by killed processes (only those no live process holds).
# Once per top-level command: a study's parallel rig.sh runs inherit CABRIG_SHM_CLEANED and skip
# it, so no clean-up runs while a sibling run's nodes are starting.
cabrig_clean_shm() {
  [ -n "${CABRIG_SHM_CLEANED:-}" ] && return 0
  "$CABRIG_VENV/bin/python" -m cabrig_common.dds clean-shm --quiet
  export CABRIG_SHM_CLEANED=1
}
