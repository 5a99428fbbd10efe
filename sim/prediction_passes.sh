# Sourced by sim/prediction_convergence.sh and sim/prediction_shadow.sh: the working directory
# for their passes and the pass runner. Not a tool of its own.
#   PASSES_DIR: keep the passes' CSVs there (default: a temporary directory, removed at exit).
#   PASS_LABEL: the prefix of the progress line ("== <label>: <pass>").
# pass NAME [VAR=VALUE...]: sim/prediction_sweeps.sh with the exact model, its CSVs kept, into
# $work/NAME, with the given environment (PREDICT_EXTRA, SIM_SUBSTEPS, RESOLUTION, ...).
[ -x build/release/sim/agat-sim ] || { echo "${PASS_LABEL}: build first: cmake --preset release && cmake --build --preset release" >&2; exit 1; }
if [ -n "${PASSES_DIR:-}" ]; then
  work=$PASSES_DIR
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi
pass() {
  local name=$1
  shift
  echo "== ${PASS_LABEL}: $name" >&2
  rm -rf "${work:?}/$name"
  env OUT="$work/$name" MODELS=exact KEEP_CSV=1 "$@" sim/prediction_sweeps.sh > /dev/null
}
