#!/bin/sh
# Throughput of bag I/O against the stepping-only rate (docs/PERFORMANCE.md, "Bag I/O").
# usage: tools/bench_io.sh [SOURCE_DIR]   (default: this checkout; give a checkout of another
# commit to measure it with the same venv). Prints, per line: what, wall s, and the rate.
# Marginal rates (difference of a long and a short batch) leave out the process start-up.
set -e
HERE=$(cd "$(dirname "$0")/.." && pwd)
SRC=$(cd "${1:-$HERE}" && pwd)
PY=${PYTHON:-$HERE/.venv/bin/python}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$SRC"
export PYTHONPATH="$SRC"

# wall() prints the CPU time (user + sys) of the command: on a shared machine the wall time
# follows the load of others, the CPU time much less (BENCH_CLOCK=wall for the wall time)
wall() {
    $PY -c 'import resource, subprocess, sys, time
t = time.perf_counter(); subprocess.run(sys.argv[2:], stdout=subprocess.DEVNULL, check=True)
r = resource.getrusage(resource.RUSAGE_CHILDREN)
print("%.2f" % (time.perf_counter() - t if sys.argv[1] == "wall" else r.ru_utime + r.ru_stime))' "${BENCH_CLOCK:-cpu}" "$@"
}
calc() { awk "BEGIN {printf \"%.1f\", $1}"; }
median=$($PY -m vehicle_sim.cli bench --integrator ab2 --steps 5000 | awk '$1 == "ab2" {print $3}')
echo "bench ab2 median step ${median} us: stepping-only $(calc "2000 / $median") sim s/wall s"
for i in 1 2 3 4 5 6; do cp -r "$HERE/bags/node_closed_loop" "$T/ncl$i"; done
w2=$(wall $PY -m vehicle_sim.cli replay "$T/ncl1" "$T/ncl2" --plots none --out "$T/r2")
w6=$(wall $PY -m vehicle_sim.cli replay "$T"/ncl[1-6] --plots none --out "$T/r6")
echo "replay 2 bags ${w2} s, 6 bags ${w6} s (25.07 s each): end to end $(calc "6 * 25.074 / $w6"), marginal $(calc "4 * 25.074 / ($w6 - $w2)") sim s/wall s"
r1=$(wall $PY -m vehicle_sim.cli run launch-and-stop --out "$T/run1")
r2=$(wall $PY -m vehicle_sim.cli run launch-and-stop --step 0.001 --out "$T/run2")
n1=$(wall $PY -m vehicle_sim.cli run launch-and-stop)
n2=$(wall $PY -m vehicle_sim.cli run launch-and-stop --step 0.001)
echo "run launch-and-stop --out (25 s, every step written): ${r1} s at 2 ms, ${r2} s at 1 ms: end to end $(calc "25 / $r1"), marginal $(calc "0.002 * 12500 / ($r2 - $r1)") sim s/wall s at 2 ms"
echo "run launch-and-stop without a bag: ${n1} s at 2 ms, ${n2} s at 1 ms: marginal $(calc "0.002 * 12500 / ($n2 - $n1)") sim s/wall s at 2 ms"
