# Helpers for the CLI tests. Each test script sources this, defines case_<name> functions and ends
# with `run_case "$@"`. A case fails with a message on stderr and exit 1.
set -u -o pipefail
: "${VPR_BIN:?VPR_BIN must point at the built binaries}"
: "${VPR_SRC:?VPR_SRC must point at the source tree}"
export PATH="$VPR_BIN:$PATH"
EXAMPLES="$VPR_SRC/formats/examples"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/vpr-cli.XXXXXX")
trap 'rm -rf "$WORK"' EXIT

fail() { echo "FAIL: $*" >&2; exit 1; }

# run CMD...: runs it, leaving $status, $out (stdout) and $err (stderr).
run() {
  "$@" >"$WORK/stdout" 2>"$WORK/stderr" </dev/null
  status=$?
  out=$(cat "$WORK/stdout")
  err=$(cat "$WORK/stderr")
}

expect_status() { [ "$status" -eq "$1" ] || fail "expected exit $1, got $status; stderr: $err"; }
expect_out_contains() { grep -qF -- "$1" "$WORK/stdout" || fail "stdout lacks '$1'; stdout: $out"; }
expect_err_contains() { grep -qF -- "$1" "$WORK/stderr" || fail "stderr lacks '$1'; stderr: $err"; }
# True if the tool TOOL was built with a sanitizer (it links libasan or libtsan): resident memory
# then measures the sanitizer's shadow and quarantine, not ours, so memory bounds are not checked.
# (ldd's whole output is taken first: grep -q on the pipe would quit early, and under pipefail the
# SIGPIPE of ldd would make the answer false.)
sanitized() {
  case "$(ldd "$(command -v "$1")" 2>/dev/null)" in
    *libasan.so* | *libtsan.so*) return 0 ;;
    *) return 1 ;;
  esac
}
expect_no_stdout() { [ ! -s "$WORK/stdout" ] || fail "expected nothing on stdout, got: $out"; }

run_case() {
  local name=${1:?case name}
  declare -F "case_$name" >/dev/null || fail "no such case: $name"
  "case_$name"
  echo "ok: $name"
}
