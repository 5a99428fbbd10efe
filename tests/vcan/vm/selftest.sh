#!/usr/bin/env bash
# End-to-end check of the vcan QEMU VM harness (fetch.sh, make-initramfs.sh,
# run-vm.sh). Runnable by hand; exits 0 only when every check passed.
#
# usage: tests/vcan/vm/selftest.sh [--cache DIR] [--work DIR] [--accel auto|kvm|tcg]
#            [--smp N] [--timeout SECONDS]
#   --cache DIR   fetch.sh cache (default <repo>/build/vcan-vm/cache)
#   --work DIR    scratch files: initramfs, C program, out dirs, console logs
#                 (default <repo>/build/vcan-vm/selftest)
#   --accel, --smp, --timeout   passed to run-vm.sh (defaults: auto, 2, 300)
#
# Builds one initramfs with a dynamically linked C program compiled here
# (`--bin`: it prints "hello from guest", opens socket(PF_CAN, SOCK_RAW,
# CAN_RAW), binds to vcan0 and sends 456#DEADBEEF) and a guest script that
# checks vcan0, runs `candump -L vcan0 > /out/dump.log &`, sends 123#1122334455667788
# and 000#01 with cansend, runs the C program, stops candump and exits with the
# status given on the kernel command line (agat_selftest_status=N, passed with
# run-vm.sh --append). Then boots it three times and asserts:
#   1. status 0: run-vm.sh exits 0; OUT/dump.log holds all three frames in
#      candump -L format; the console shows "hello from guest"
#   2. status 3: run-vm.sh exits 3
#   3. the guest crashes the kernel (sysrq c) before the marker: run-vm.sh exits
#      125 (no success without the AGAT-VM-EXIT marker)
# Prints the wall time of each step and each boot's time to the marker.
set -euo pipefail

prog=selftest.sh
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../../.." && pwd)"
die() { echo "$prog: error: $*" >&2; exit 2; }
usage() { sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; }

cache="$repo/build/vcan-vm/cache"
work="$repo/build/vcan-vm/selftest"
run_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --cache|--work|--accel|--smp|--timeout)
      [ $# -ge 2 ] || die "$1 needs an argument (see --help)"
      case "$1" in
        --cache) cache=$2 ;;
        --work) work=$2 ;;
        *) run_args+=("$1" "$2") ;;
      esac
      shift ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  shift
done
command -v gcc >/dev/null 2>&1 || die "'gcc' not found (Debian package: build-essential)"

failures=0
pass() { echo "$prog: PASS: $*"; }
fail() { echo "$prog: FAIL: $*" >&2; failures=$((failures + 1)); }
check() {  # check DESCRIPTION COMMAND...: PASS when COMMAND succeeds
  local what=$1; shift
  if "$@"; then pass "$what"; else fail "$what"; fi
}
now() { echo "$EPOCHREALTIME"; }
since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }

mkdir -p "$work"
t_all=$(now)

# ---------------------------------------------------------------- fetch
t=$(now)
"$here/fetch.sh" "$cache"
echo "$prog: fetch.sh took $(since "$t")s"

# ---------------------------------------------------------------- guest program
cat > "$work/agat-hello-can.c" <<'EOF'
/* vcan VM selftest: a dynamically linked host program run in the guest. */
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

int main(void) {
  printf("hello from guest\n");
  fflush(stdout);
  int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (s < 0) { perror("agat-hello-can: socket(PF_CAN, SOCK_RAW, CAN_RAW)"); return 10; }
  struct ifreq ifr;
  memset(&ifr, 0, sizeof ifr);
  strncpy(ifr.ifr_name, "vcan0", IFNAMSIZ - 1);
  if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) { perror("agat-hello-can: SIOCGIFINDEX vcan0"); return 11; }
  struct sockaddr_can addr;
  memset(&addr, 0, sizeof addr);
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) { perror("agat-hello-can: bind vcan0"); return 12; }
  struct can_frame f;
  memset(&f, 0, sizeof f);
  f.can_id = 0x456;
  f.can_dlc = 4;
  memcpy(f.data, "\xde\xad\xbe\xef", 4);
  if (write(s, &f, sizeof f) != (ssize_t)sizeof f) { perror("agat-hello-can: write"); return 13; }
  close(s);
  printf("agat-hello-can: sent 456#DEADBEEF on vcan0\n");
  return 0;
}
EOF
gcc -O2 -Wall -Wextra -o "$work/agat-hello-can" "$work/agat-hello-can.c"
if ldd "$work/agat-hello-can" | grep -q 'libc\.so'; then
  pass "agat-hello-can is dynamically linked ($(ldd "$work/agat-hello-can" | awk '/=>/ {print $1}' | tr '\n' ' '))"
else
  fail "agat-hello-can is not dynamically linked against libc: the --bin check would prove nothing"
fi

# ---------------------------------------------------------------- guest script
cat > "$work/guest.sh" <<'EOF'
# vcan VM selftest guest script (run by /init as `sh /guest.sh`).
fail() { echo "selftest-guest: FAIL: $*"; exit 90; }
status=0; crash=0
for a in $(cat /proc/cmdline); do
  case "$a" in
    agat_selftest_status=*) status=${a#*=} ;;
    agat_selftest_crash=1) crash=1 ;;
  esac
done

[ -d /sys/class/net/vcan0 ] || fail "vcan0 does not exist"
[ "$(cat /sys/class/net/vcan0/type)" = 280 ] || fail "vcan0 is not a CAN device (type $(cat /sys/class/net/vcan0/type))"
ip link show vcan0 | grep -q 'UP' || fail "vcan0 is not up"
echo "selftest-guest: vcan0 exists and is up"

if [ "$crash" = 1 ]; then
  echo "selftest-guest: crashing the kernel on purpose (sysrq c)"
  echo c > /proc/sysrq-trigger
  sleep 30
  fail "still alive after sysrq c"
fi

candump -L vcan0 > /out/dump.log &
dump_pid=$!
# Wait until candump's CAN_RAW socket is bound: its receiver shows up in procfs
# as "   vcan0  000  00000000  <function> <userdata> <matches>  raw" (an idle
# device is listed as "(vcan0: no entry)", which must not count).
i=0
while ! grep -Eq '^[[:space:]]+vcan0[[:space:]].*[[:space:]]raw$' /proc/net/can/rcvlist_all 2>/dev/null; do
  i=$((i + 1)); [ "$i" -le 100 ] || fail "candump did not bind to vcan0 within 5 s"
  usleep 50000
done
cansend vcan0 123#1122334455667788 || fail "cansend 123#1122334455667788"
cansend vcan0 000#01 || fail "cansend 000#01"
agat-hello-can || fail "agat-hello-can exited with $?"
usleep 200000
kill "$dump_pid"
wait "$dump_pid" 2>/dev/null
echo "selftest-guest: candump -L vcan0 recorded:"
cat /out/dump.log
echo "selftest-guest: exiting with status $status"
exit "$status"
EOF

t=$(now)
"$here/make-initramfs.sh" --cache "$cache" --out "$work/initrd.gz" \
  --guest-script "$work/guest.sh" --bin "$work/agat-hello-can"
echo "$prog: make-initramfs.sh took $(since "$t")s"

# ---------------------------------------------------------------- boots
boot() {  # boot NAME APPEND -> sets rc; console in $work/NAME.console.log
  local name=$1 append=$2 t
  echo "$prog: ---- boot '$name' (--append '$append')"
  t=$(now)
  set +e
  "$here/run-vm.sh" --cache "$cache" --initrd "$work/initrd.gz" --out-dir "$work/out-$name" \
    --console-log "$work/$name.console.log" --append "$append" "${run_args[@]}"
  rc=$?
  set -e
  echo "$prog: boot '$name': run-vm.sh exit status $rc after $(since "$t")s"
}

frame_line() {  # candump -L line for FRAME on vcan0
  grep -Eq "^\([0-9]+\.[0-9]{6}\) vcan0 $1\$" "$2"
}

boot status0 "agat_selftest_status=0"
check "status 0: run-vm.sh exits 0 (got $rc)" [ "$rc" -eq 0 ]
dump="$work/out-status0/dump.log"
if [ -f "$dump" ]; then
  for fr in 123#1122334455667788 000#01 456#DEADBEEF; do
    check "dump.log has '(<sec>.<usec>) vcan0 $fr' (candump -L format)" frame_line "$fr" "$dump"
  done
else
  fail "no dump.log in $work/out-status0 (the /out folder did not come back)"
fi
check "the --bin program ran in the guest (console: hello from guest)" \
  grep -q '^hello from guest$' "$work/status0.console.log"

boot status3 "agat_selftest_status=3"
check "status 3: run-vm.sh exits 3 (got $rc)" [ "$rc" -eq 3 ]

boot crash "agat_selftest_crash=1"
check "kernel crash before the marker: run-vm.sh exits 125 (got $rc)" [ "$rc" -eq 125 ]

echo "$prog: total $(since "$t_all")s; initramfs $(( $(stat -c %s "$work/initrd.gz") / 1024 )) KiB"
if [ "$failures" -ne 0 ]; then
  echo "$prog: FAIL: $failures check(s) failed" >&2
  exit 1
fi
echo "$prog: all checks passed"
