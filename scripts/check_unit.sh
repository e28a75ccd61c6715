#!/bin/sh
# Check a systemd unit as CI can without systemd running: `systemd-analyze verify` must print
# nothing at all (it exits 0 on unknown keys and bad values, only warning), and the offline
# security review must score the unit at most MAX_EXPOSURE (default 3.0).
#
# verify runs in a scratch root (--root) holding this machine's own units (for sysinit.target
# and the other default dependencies) and an executable stub at the unit's ExecStart path, so
# it checks every key and value, the dependencies and that ExecStart names an absolute path,
# but not the program, the user, the devices or whether the sandbox lets the node run: that
# needs systemd as PID 1 (docs/deployment.md, "Checking the unit").
#
# Usage: scripts/check_unit.sh [UNIT]   (default systemd/rasmc-offboard.service)
set -eu

unit=${1:-systemd/rasmc-offboard.service}
max=${MAX_EXPOSURE:-3.0}

if ! command -v systemd-analyze >/dev/null 2>&1; then
    echo "check-unit: systemd-analyze not found; skipped"
    exit 0
fi
[ -f "$unit" ] || { echo "check-unit: no such unit file: $unit" >&2; exit 2; }

root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT INT TERM
name=$(basename "$unit")
mkdir -p "$root/etc/systemd/system" "$root/usr/lib/systemd/system"
for dir in /usr/lib/systemd/system /lib/systemd/system; do
    [ -d "$dir" ] && cp -a "$dir/." "$root/usr/lib/systemd/system/"
done
cp "$unit" "$root/etc/systemd/system/$name"
for exe in $(sed -n 's/^Exec[A-Za-z]*=[-@:+!]*\([^ ]*\).*/\1/p' "$unit"); do
    case $exe in
        /*) mkdir -p "$root$(dirname "$exe")" && printf '#!/bin/sh\n' >"$root$exe" && chmod 755 "$root$exe" ;;
    esac
done

out=$(systemd-analyze verify --man=no --root="$root" "$name" 2>&1) && rc=0 || rc=$?
if [ "$rc" -ne 0 ] || [ -n "$out" ]; then
    printf '%s\n' "$out"
    echo "check-unit: systemd-analyze verify $unit: not clean (exit $rc)" >&2
    exit 1
fi
echo "check-unit: systemd-analyze verify $unit: clean"

threshold=$(awk -v m="$max" 'BEGIN { printf "%d", m * 10 + 0.5 }')
out=$(systemd-analyze security --offline=true --threshold="$threshold" "$unit" 2>&1) && rc=0 || rc=$?
score=$(printf '%s\n' "$out" | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
if [ -z "$score" ]; then
    printf '%s\n' "$out"
    echo "check-unit: no exposure score in the output of systemd-analyze security" >&2
    exit 1
fi
if [ "$rc" -ne 0 ] || ! awk -v s="$score" -v m="$max" 'BEGIN { exit !(s <= m) }'; then
    printf '%s\n' "$out" | grep '✗' || true
    echo "check-unit: security exposure $score > $max" >&2
    exit 1
fi
echo "check-unit: security exposure $score <= $max"
