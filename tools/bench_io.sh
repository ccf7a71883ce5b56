#!/bin/sh
# Throughput of bag I/O against the stepping-only rate (docs/PERFORMANCE.md, "Bag I/O").
# usage: tools/bench_io.sh [SOURCE_DIR]   (default: this checkout; give a checkout of another
# commit to measure it with the same venv). Prints, per line: what, CPU s, and the rate in
# simulated s per CPU s. Every time is the least of REPEAT runs (default 3): on a shared
# machine the others only ever add to a run's time.
# Marginal rates (difference of a long and a short batch) leave out the process start-up.
set -e
HERE=$(cd "$(dirname "$0")/.." && pwd)
SRC=$(cd "${1:-$HERE}" && pwd)
PY=${PYTHON:-$HERE/.venv/bin/python}
REPEAT=${REPEAT:-3}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$SRC"
export PYTHONPATH="$SRC"

# least() prints the least CPU time (user + sys) of REPEAT runs of the command: on a shared
# machine the wall time follows the load of others, the CPU time much less
# (BENCH_CLOCK=wall for the wall time); the output directory (-o DIR) is removed before each
least() {
    $PY -c 'import os, resource, shutil, subprocess, sys, time
clock, repeat, out, cmd = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
best = None
for _ in range(repeat):
    shutil.rmtree(out, ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    rc = subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode
    if rc not in (0, 1):        # 1: a replayed signal out of tolerance (the physics of
        sys.exit(f"{cmd}: exit {rc}")   # another commit): the work was done all the same
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    used = (time.perf_counter() - t if clock == "wall" else
            r.ru_utime + r.ru_stime - before.ru_utime - before.ru_stime)
    best = used if best is None else min(best, used)
print("%.2f" % best)' "${BENCH_CLOCK:-cpu}" "$REPEAT" "$@"
}
calc() { awk "BEGIN {printf \"%.1f\", $1}"; }
median=$($PY -m vehicle_sim.cli bench --integrator ab2 --steps 5000 | awk '$1 == "ab2" {print $3}')
echo "bench ab2 median step ${median} us: stepping-only $(calc "2000 / $median") sim s/s"
for i in 1 2 3 4 5 6; do cp -r "$HERE/bags/node_closed_loop" "$T/ncl$i"; done
w2=$(least "$T/r2" $PY -m vehicle_sim.cli replay "$T/ncl1" "$T/ncl2" --plots none --out "$T/r2")
w6=$(least "$T/r6" $PY -m vehicle_sim.cli replay "$T"/ncl[1-6] --plots none --out "$T/r6")
# the simulated time of one bag as the replay reports it (the lockstep runs to the bag's
# last message: more than the metadata's duration)
sim=$($PY -c 'import json, sys; print(json.load(open(sys.argv[1]))["bags"][0]["sim_duration_s"])' "$T/r6/report.json")
echo "replay 2 bags ${w2} s, 6 bags ${w6} s (${sim} s each): end to end $(calc "6 * $sim / $w6"), marginal $(calc "4 * $sim / ($w6 - $w2)") sim s/s"
# run: 25 s simulated at 2 ms (12 500 steps) and at 0.5 ms (50 000): marginal cost per step;
# --out writes the outputs at the node's rates (every 5th step at 2 ms): --decimate 5 at both
# steps, so that the outputs scale with the steps (the 2 ms bag is the default one)
r1=$(least "$T/run" $PY -m vehicle_sim.cli run launch-and-stop --decimate 5 --out "$T/run")
r4=$(least "$T/run" $PY -m vehicle_sim.cli run launch-and-stop --decimate 5 --step 0.0005 --out "$T/run")
n1=$(least "$T/none" $PY -m vehicle_sim.cli run launch-and-stop)
n4=$(least "$T/none" $PY -m vehicle_sim.cli run launch-and-stop --step 0.0005)
echo "run launch-and-stop --out (25 s, the node's rates): ${r1} s at 2 ms, ${r4} s at 0.5 ms: end to end $(calc "25 / $r1"), marginal $(calc "0.002 * 37500 / ($r4 - $r1)") sim s/s at 2 ms"
echo "run launch-and-stop without a bag: ${n1} s at 2 ms, ${n4} s at 0.5 ms: end to end $(calc "25 / $n1"), marginal $(calc "0.002 * 37500 / ($n4 - $n1)") sim s/s at 2 ms"
