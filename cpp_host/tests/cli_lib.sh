# Sourced by the command-line tests: a temporary folder removed on exit, and `fails`, which
# runs bpm-render ($exe) and requires a non-zero exit with exactly one stderr line matching.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

fails() {  # fails EXPECTED_MESSAGE_REGEX ARGS...: non-zero exit, one stderr line matching
    local want=$1
    shift
    "$exe" "$@" >"$tmp/out" 2>"$tmp/err"
    local rc=$?
    local lines
    lines=$(wc -l <"$tmp/err")
    if [ "$rc" -eq 0 ]; then echo "expected failure, got exit 0: $*"; exit 1; fi
    if [ "$lines" -ne 1 ]; then echo "expected one line on stderr, got $lines:"; cat "$tmp/err"; exit 1; fi
    if ! grep -qE "^bpm-render: .*$want" "$tmp/err"; then echo "stderr does not match '$want':"; cat "$tmp/err"; exit 1; fi
    echo "exit $rc: $(cat "$tmp/err")"
}
