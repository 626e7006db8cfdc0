#!/usr/bin/env bash
# One run of the cabrig node graph: every node its own process, recorded to a bag. See --help.
set -uo pipefail
# The whole script is one compound command: bash parses it before running it, so editing this
# file cannot disturb runs in progress.
{

usage() {
  cat <<'USAGE'
usage: scripts/rig.sh --scenario S --controller NAME [--controller NAME ...] --bag DIR [options]

Starts the cabrig node graph for one run, each node as its own process (`ros2 run <pkg> <exe>`
where a ros2 CLI with the cabrig packages exists, the console scripts otherwise): the bag
recorder, the damper mux, one controller node per --controller (hot standby behind the mux),
the road rig, controller_select (with --switch) and last the plant. Records every topic to the
bag DIR, stops every process it started (also on Ctrl-C / SIGTERM) and exits 0 when the run
completed (the plant finished --duration and the recorder closed the bag). Hot standby: a
controller (not the fallback) that dies while the fallback runs is an event, listed with its
time at the end and in DIR/logs/events.log; a dead plant, mux, recorder, road rig or fallback
fails the run.

required:
  --scenario S          road scenario: less, badly, iso_A..iso_H, long_dip, bump, pothole,
                        lane_change_1s, lane_change_3s, sweep
  --controller NAME     controller preset (passive, skyhook_active_c20, skyhook_semi_c5,
                        modal_active_h100_r50_p100, lqr_q10, ...); repeat for hot standby
  --bag DIR             bag directory to create (must not exist); node logs go to DIR/logs/

options:
  --select NAME         controller active from the start (default: the first --controller)
  --switch T:NAME       select NAME at sim time T s (repeatable), e.g. --switch 5.0:lqr_q10
  --fallback NAME       controller the mux uses when the active one falls silent (one of the
                        --controller options; default passive if given, else the first one)
  --duration S          simulated seconds (default: the scenario's, e.g. 20 for less/badly)
  --seed N              road seed (default: the road rig's)
  --speed V             truck speed, m/s (default: the scenario's, 19.44 = 70 km/h)
  --hardware H          damper hardware at every corner: active, semi_active (realistic),
                        active_ideal, semi_active_ideal (the thesis's ideal ones), passive or
                        passive_linear (default: what the controllers need: active if any
                        is active, else semi_active if any is, else passive)
  --hardware-front H, --hardware-rear H   the same per axle of the cab
  --configuration C     vehicle configuration: rig (four-post rig, fifth-wheel ballast) or
                        driving (the semitrailer's share rolling with the tractor); default:
                        driving for the lane changes, rig for every other scenario
  --params-file FILE    ROS parameters YAML passed to every node (vehicle overrides)
  --realtime            wall-clock run (400 Hz timers) instead of lockstep sim time
  --step-timeout S      lockstep: wall s the plant waits for a step's command before the
                        dampers go fail-safe (plant step_timeout; the mux's command_timeout is
                        half of it); default 5, longer than the nodes' own 1 s so that a loaded
                        machine slows a run down instead of changing its result
  --timeout S           give up (exit 1) after S wall seconds (default 120 + 20 x duration)
  --quiet               no progress line
  -h, --help            this help

environment: ROS_DOMAIN_ID (default 0); CABRIG_DDS_PROFILE (default loopback: every socket on
127.0.0.1; none to spread nodes over machines, see README); ROS_AUTOMATIC_DISCOVERY_RANGE.
exit status: 0 run completed, 1 run failed (see DIR/logs/), 2 invalid options, 130 interrupted.
USAGE
}

die() { echo "rig.sh: error: $*" >&2; exit 2; }

# ---- options (checked before anything starts) -------------------------------------------------
CHECK_ARGS=()
REALTIME=0
QUIET=0
TIMEOUT=""
STEP_TIMEOUT=5
while [ $# -gt 0 ]; do
  opt=$1
  case "$opt" in
    --*=*) set -- "${opt%%=*}" "${opt#*=}" "${@:2}"; continue ;;
  esac
  case "$opt" in
    -h|--help) usage; exit 0 ;;
    --realtime) REALTIME=1; shift ;;
    --quiet) QUIET=1; shift ;;
    --timeout|--step-timeout)
      [ $# -ge 2 ] || die "$opt needs a value"
      [[ $2 =~ ^[0-9]*[.]?[0-9]+$ ]] && [[ $2 =~ [1-9] ]] ||
        die "$opt must be a positive number of seconds, got '$2'"
      if [ "$opt" = --timeout ]; then TIMEOUT=$2; else STEP_TIMEOUT=$2; fi
      shift 2 ;;
    --scenario|--controller|--select|--fallback|--switch|--duration|--seed|--speed|--hardware|\
    --hardware-front|--hardware-rear|--bag|--params-file|--configuration)
      [ $# -ge 2 ] && [[ $2 != --* ]] || die "$opt needs a value (see --help)"
      CHECK_ARGS+=("$opt" "$2"); shift 2 ;;
    *) die "unknown option '$opt' (see --help)" ;;
  esac
done

# shellcheck source=scripts/env.sh
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" || exit 1
cabrig_clean_shm  # stale Fast DDS shared memory of killed runs (live processes' stays)
SETTINGS=$(python -m cabrig_study.rigargs "${CHECK_ARGS[@]}") || exit 2
eval "$SETTINGS"
[ -n "$TIMEOUT" ] || TIMEOUT=$(python -c "print(120 + 20 * $DURATION)")

if [ "$REALTIME" = 1 ]; then
  MODE=(-p mode:=realtime -p use_sim_time:=false)
else
  MODE=(-p mode:=lockstep -p use_sim_time:=true)
fi
COMMON=("${MODE[@]}")
[ -n "$PARAMS_FILE" ] && COMMON+=(--params-file "$PARAMS_FILE")

# Every executable must exist before the first one starts.
NEEDED=(bag_recorder_node damper_mux road_rig_node plant_node "${EXECUTABLES[@]}")
[ "${#SCHEDULE[@]}" -gt 0 ] && NEEDED+=(controller_select)
for exe in "${NEEDED[@]}"; do
  command -v "$exe" >/dev/null 2>&1 || command -v ros2 >/dev/null 2>&1 ||
    die "executable '$exe' not found (are the cabrig packages installed? source scripts/env.sh)"
done

# ---- process management ------------------------------------------------------------------------
# Job control (set -m while forking) gives every node a process group of its own: Ctrl-C reaches
# only this script, which then stops the nodes in order; a node started through `ros2 run` is
# stopped with its wrapper. (With job control off again, bash prints no job notices.)
LOGS="$BAG.logs"  # the recorder creates $BAG itself; the logs move to $BAG/logs/ at the end
mkdir -p "$LOGS"
USE_ROS2=0
if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix cab_plant >/dev/null 2>&1; then
  USE_ROS2=1
fi
PIDS=()
LABELS=()

start_node() {  # label package executable [args...]
  local label=$1 pkg=$2 exe=$3
  shift 3
  local cmd=("$exe" "$@")
  [ "$USE_ROS2" = 1 ] && cmd=(ros2 run "$pkg" "$exe" "$@")
  set -m
  "${cmd[@]}" >"$LOGS/$label.log" 2>&1 </dev/null &
  set +m
  PIDS+=("$!")
  LABELS+=("$label")
}

alive() { kill -0 "$1" 2>/dev/null; }

signal_group() {  # signal pid: to its process group (falls back to the pid itself)
  kill "-$1" -- "-$2" 2>/dev/null || kill "-$1" "$2" 2>/dev/null
}

stop_pids() {  # timeout label=pid...: SIGINT to all at once, SIGKILL to those left after timeout
  local timeout=$1 waited=0 entry left
  shift
  for entry in "$@"; do alive "${entry#*=}" && signal_group INT "${entry#*=}"; done
  while [ "$waited" -lt $((timeout * 10)) ]; do
    left=0
    for entry in "$@"; do alive "${entry#*=}" && left=1; done
    [ "$left" = 0 ] && return 0
    sleep 0.1
    waited=$((waited + 1))
  done
  for entry in "$@"; do
    if alive "${entry#*=}"; then
      echo "rig.sh: ${entry%%=*} did not stop within ${timeout} s; killing it" >&2
      signal_group KILL "${entry#*=}"
    fi
  done
}

RECORDER_RC=""
STOPPED=0
stop_all() {  # every node but the recorder (newest first), then the recorder so it closes the bag
  [ "$STOPPED" = 1 ] && return
  STOPPED=1
  local i others=()
  for ((i = 1; i < ${#PIDS[@]}; i++)); do others+=("${LABELS[$i]}=${PIDS[$i]}"); done
  [ "${#others[@]}" -gt 0 ] && stop_pids 10 "${others[@]}"
  for ((i = 1; i < ${#PIDS[@]}; i++)); do wait "${PIDS[$i]}" 2>/dev/null; done
  if [ "${#PIDS[@]}" -gt 0 ]; then
    stop_pids 30 "${LABELS[0]}=${PIDS[0]}"
    wait "${PIDS[0]}" 2>/dev/null
    RECORDER_RC=$?
  fi
  if [ -d "$BAG" ]; then
    mv "$LOGS" "$BAG/logs"
    LOGS="$BAG/logs"
  fi
}

on_signal() {
  trap - INT TERM
  echo >&2
  echo "rig.sh: interrupted; stopping the nodes" >&2
  stop_all
  exit 130
}
trap on_signal INT TERM
trap stop_all EXIT

# ---- the run -----------------------------------------------------------------------------------
ros_list() {  # bash words -> a ROS string-array literal: ['a', 'b']
  local out="" x
  for x in "$@"; do out+="${out:+, }'$x'"; done
  printf "[%s]" "$out"
}

ROAD=(-p "scenario:=$SCENARIO")
PLANT=(-p "duration:=$DURATION" -p "hardware_front:=$HW_FRONT" -p "hardware_rear:=$HW_REAR"
       -p "configuration:=$CONFIGURATION")
# Step 0 waits until every controller, the mux and the recorder subscribe to the state.
PLANT+=(-p "state_subscribers:=$(( ${#CONTROLLERS[@]} + 2 ))")
[ -n "$SEED" ] && ROAD+=(-p "seed:=$SEED")
[ -n "$SPEED" ] && ROAD+=(-p "speed:=$SPEED") && PLANT+=(-p "speed:=$SPEED")
WAIT_REC=true
MUX=()
if [ "$REALTIME" = 1 ]; then
  WAIT_REC=false
else
  PLANT+=(-p "step_timeout:=$STEP_TIMEOUT")
  MUX+=(-p "command_timeout:=$(python -c "print($STEP_TIMEOUT / 2)")")
fi

echo "rig.sh: scenario $SCENARIO, ${DURATION} s, controllers ${CONTROLLERS[*]} (active: $SELECT)," \
  "hardware $HW_FRONT/$HW_REAR, vehicle $CONFIGURATION, $([ "$REALTIME" = 1 ] && echo realtime || echo lockstep)," \
  "bag $BAG"
# Start order: the recorder and the mux before the plant steps; the plant last (it waits for the
# recorder's progress and a damper command publisher, then for the road samples).
start_node recorder comfort_eval bag_recorder_node --ros-args "${COMMON[@]}" -p "bag:=$BAG"
start_node damper_mux cab_controller damper_mux --ros-args "${COMMON[@]}" \
  -p "controllers:=$(ros_list "${CONTROLLERS[@]}")" -p "initial:=$SELECT" \
  -p "fallback:=$FALLBACK" "${MUX[@]}"
for i in "${!CONTROLLERS[@]}"; do
  name=${CONTROLLERS[$i]}
  start_node "$name" cab_controller "${EXECUTABLES[$i]}" --ros-args "${COMMON[@]}" \
    -r "__node:=$name" -p "preset:=$name"
done
start_node road_rig road_rig road_rig_node --ros-args "${COMMON[@]}" "${ROAD[@]}"
if [ "${#SCHEDULE[@]}" -gt 0 ]; then
  start_node controller_select cab_controller controller_select --ros-args "${COMMON[@]}" \
    -p "schedule:=$(ros_list "${SCHEDULE[@]}")" -p subscribers:=2  # mux + recorder
fi
start_node plant cab_plant plant_node --ros-args "${COMMON[@]}" "${PLANT[@]}" \
  -p "wait_for_recorder:=$WAIT_REC"
PLANT_PID=${PIDS[-1]}
SELECT_PID=""
SELECT_DONE=""
[ "${#SCHEDULE[@]}" -gt 0 ] && SELECT_PID=${PIDS[-2]}

# ---- wait for the plant ------------------------------------------------------------------------
is_standby() {  # label: a controller other than the fallback, while the fallback still runs
  local name=$1 i c known=0
  [ "$name" = "$FALLBACK" ] && return 1
  for c in "${CONTROLLERS[@]}"; do [ "$c" = "$name" ] && known=1; done
  [ "$known" = 1 ] || return 1
  for i in "${!LABELS[@]}"; do
    [ "${LABELS[$i]}" = "$FALLBACK" ] && { alive "${PIDS[$i]}"; return; }
  done
  return 1
}
START=$SECONDS
START_NS=$(date +%s%N)
FAILED=""
EVENTS=()    # hot standby: controllers that died while the mux had a live fallback
declare -A GONE=()
while alive "$PLANT_PID"; do
  for i in "${!PIDS[@]}"; do
    pid=${PIDS[$i]}
    { [ "$pid" = "$PLANT_PID" ] || [ "$pid" = "$SELECT_DONE" ] || [ -n "${GONE[$pid]:-}" ] ||
      alive "$pid"; } && continue
    if [ "$pid" = "$SELECT_PID" ]; then  # controller_select ends once its switches are confirmed
      wait "$pid"
      rc=$?
      SELECT_DONE=$pid
      [ "$rc" = 0 ] && continue
      FAILED="controller_select exited with status $rc (a switch was refused or not confirmed)"
    elif is_standby "${LABELS[$i]}"; then  # the mux falls back to the fallback: an event
      wait "$pid"
      rc=$?
      GONE[$pid]=1
      at=$(( ($(date +%s%N) - START_NS) / 1000000 ))
      EVENTS+=("controller ${LABELS[$i]} died (status $rc) at $((at / 1000)).$(printf %03d $((at % 1000))) s wall after the start")
      echo "rig.sh: ${EVENTS[-1]}; the mux falls back to $FALLBACK" >&2
      continue
    else
      FAILED="${LABELS[$i]} exited before the run ended"
    fi
    break 2
  done
  if [ $((SECONDS - START)) -gt "${TIMEOUT%.*}" ]; then
    FAILED="timeout: the run took more than $TIMEOUT s (wall)"
    break
  fi
  sleep 0.2
done
PLANT_RC=""
if [ -z "$FAILED" ]; then
  wait "$PLANT_PID"
  PLANT_RC=$?
  [ "$PLANT_RC" = 0 ] || FAILED="the plant exited with status $PLANT_RC"
fi
stop_all
if [ -z "$FAILED" ] && [ "$RECORDER_RC" != 0 ]; then
  FAILED="the recorder exited with status $RECORDER_RC"
fi
if [ -z "$FAILED" ] && [ ! -f "$BAG/metadata.yaml" ]; then
  FAILED="the recorder did not close the bag ($BAG/metadata.yaml missing)"
fi
if [ -n "$FAILED" ]; then
  echo "rig.sh: run FAILED: $FAILED; node logs in $LOGS/" >&2
  for f in "$LOGS"/*.log; do
    echo "---- $(basename "$f") (last lines)" >&2
    tail -n 5 "$f" >&2
  done
  exit 1
fi
if [ "${#EVENTS[@]}" -gt 0 ]; then
  printf '%s\n' "${EVENTS[@]}" > "$LOGS/events.log"
  echo "rig.sh: events during the run (hot standby held):"
  printf '  %s\n' "${EVENTS[@]}"
fi
echo "rig.sh: run completed in $((SECONDS - START)) s wall: $BAG"
}; exit
