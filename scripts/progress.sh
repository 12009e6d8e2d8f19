# Sourced by the scripts: progress() prints one line per phase on stderr (stdout stays what
# callers parse), with the time since the first script of the command started, e.g.
#   topo_em [0:42] building (first build: about 6 minutes; log: ws/build.log)
# TOPO_EM_PROGRESS=0 silences it.
: "${TOPO_EM_T0:=$(date +%s)}"
export TOPO_EM_T0
progress() {
  [ "${TOPO_EM_PROGRESS:-1}" = 0 ] && return 0
  local s=$(($(date +%s) - TOPO_EM_T0))
  printf 'topo_em [%d:%02d] %s\n' $((s / 60)) $((s % 60)) "$*" >&2
}
# Minutes of a job that takes about cpu_minutes of CPU on this machine's cores (at least 1).
minutes_for() {
  local cpu_minutes=$1 cores
  cores=$(nproc 2>/dev/null || echo 1)
  echo $(((cpu_minutes + cores - 1) / cores))
}
