#!/usr/bin/env bash
# Third-party FMI checks of the project's FMUs: the FMU Compliance Checker (fmuCheck) and the
# Modelica Association's fmusim (Reference-FMUs v0.0.39). FOR A DEVELOPER'S SESSION, NOT FOR CI:
# CI reaches only package registries, and these tools are built from public sources outside the
# repository (docs/fmu.md, "Third-party checks (Compliance Checker, fmusim)", says how). The
# properties they found are tested in tests/fmu/ without them.
#
# Usage: tools/third_party_fmi_check.sh --fmusim PATH --fmucheck PATH [--dist DIR] [--build]
#                                       [--work DIR]
#   --dist DIR   the FMUs to check: every *.fmu below DIR (default dist/)
#   --build      first build them into DIR: build.py --trivial --platforms linux64, plus the
#                PTV bearing (table2.5-group2-ptv written to a bearing file) baked as FMI 2 and 3
#   --work DIR   logs, CSVs and state files (default: a new temporary directory)
# Per FMU: fmuCheck with the default experiment and with an input CSV (FMI 1/2 only: the
# checker has no FMI 3); fmusim (co-simulation) with the default experiment and with the input
# CSV; a state resume: run A 0..2 s; run B 0..1 s saving the serialized FMU state at the end
# (--final-fmu-state-file), then C, a new process and a new instance, 1..2 s from that state
# (--initial-fmu-state-file, no initialization): C's first row and every row after it must
# equal A's (bitwise, as printed), on a communication grid of 2^-10 s.
# fmusim 0.0.39 as released passes the state itself to fmi2FreeFMUstate/fmi3FreeFMUState
# (FMIUtil.c: FMUState where the address of the variable belongs) after saving or restoring a
# state file: the FMUs refuse that with an Error (exit 3, the state file is written) and the
# resume check fails; it needs an fmusim without that bug.
# Exit status 1 when any check failed.
set -uo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-$ROOT/.venv/bin/python}
FMUSIM="" FMUCHECK="" DIST=$ROOT/dist BUILD=0 WORK=""
while [ $# -gt 0 ]; do
    case $1 in
        --fmusim) FMUSIM=$2; shift 2 ;;
        --fmucheck) FMUCHECK=$2; shift 2 ;;
        --dist) DIST=$2; shift 2 ;;
        --build) BUILD=1; shift ;;
        --work) WORK=$2; shift 2 ;;
        -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1 (--help)" >&2; exit 2 ;;
    esac
done
[ -x "$FMUSIM" ] && [ -x "$FMUCHECK" ] || { echo "need --fmusim PATH and --fmucheck PATH (executables)" >&2; exit 2; }
WORK=${WORK:-$(mktemp -d /tmp/vfs-3rdparty.XXXXXX)}
mkdir -p "$WORK" "$DIST"
DIST=$(cd "$DIST" && pwd)

if [ $BUILD = 1 ]; then
    (cd "$ROOT" && "$PY" build.py --dest "$DIST" --trivial --platforms linux64) || exit 1
    "$PY" -c "import json, sys; from bearing_model.presets import PRESETS
json.dump(PRESETS['table2.5-group2-ptv'], open(sys.argv[1], 'w'), indent=1)" "$WORK/ptv_bearing.json" || exit 1
    for v in 2 3; do
        (cd "$ROOT" && "$PY" build.py --dest "$DIST" --bearing "$WORK/ptv_bearing.json" \
            --out "$DIST/PTVBearing-fmi$v.fmu" --fmi $v) || exit 1
    done
fi

# pythonfmu FMUs need the interpreter's libpython and packages (docs/fmu.md, "Non-Python hosts")
LIBPY=$("$PY" -c 'import sysconfig as s; print(s.get_config_var("LIBDIR") + "/" + s.get_config_var("LDLIBRARY"))')
SITE=$("$PY" -c 'import site; print(site.getsitepackages()[0])')
RUN=(env "LD_PRELOAD=$LIBPY" "PYTHONPATH=$SITE")

# input CSVs, 0..2 s every 1 ms: the bearing's orbit (ux, uy, vx, vy, W), the structure's force
"$PY" - "$WORK" <<'EOF'
import math, sys
w = 2 * math.pi
with open(f"{sys.argv[1]}/in_bearing.csv", "w") as f:
    f.write("time,ux,uy,vx,vy,W\n")
    for i in range(2001):
        t = i * 1e-3
        f.write(f"{t!r},{0.1 * math.sin(w * t)!r},{0.05 * math.sin(w * t + 1)!r},"
                f"{0.1 * w * math.cos(w * t)!r},{0.05 * w * math.cos(w * t + 1)!r},1000000.0\n")
with open(f"{sys.argv[1]}/in_structure.csv", "w") as f:
    f.write("time,Fx,Fy\n")
    for i in range(2001):
        t = i * 1e-3
        f.write(f"{t!r},{1e4 * math.sin(w * t)!r},0.0\n")
EOF

# "FMI-version kind states" of an FMU: kind = bearing (an input ux) or structure; states = 1
# when it can serialize its state
describe() {
    "$PY" - "$1" <<'EOF'
import sys, zipfile
from xml.etree import ElementTree as ET
root = ET.fromstring(zipfile.ZipFile(sys.argv[1]).read("modelDescription.xml"))
inputs = {v.get("name") for v in root.find("ModelVariables") if v.get("causality") == "input"}
cs = root.find("CoSimulation")
states = cs.get("canSerializeFMUstate", cs.get("canSerializeFMUState", "false")) == "true"
print(root.get("fmiVersion")[0], "bearing" if "ux" in inputs else "structure", int(states))
EOF
}

# fmuCheck's summary: "W warnings, E errors[, fatal]" and rc
checker() {
    local log=$1; shift
    "${RUN[@]}" timeout 600 "$FMUCHECK" -l 3 -e "$log" -o "$log.csv" "$@" >/dev/null 2>&1
    local rc=$?
    "$PY" - "$log" "$rc" <<'EOF'
import re, sys
t = open(sys.argv[1], errors="replace").read()
w = re.search(r"Checker reported:\s*(\d+) Warning", t)
e = re.search(r"(\d+) Error\(s\)", t)
f = "Fatal" in t.split("FMU check summary")[-1]
fmu = re.search(r"FMU reported:\s*(\d+) warning", t)
ok = sys.argv[2] == "0" and w and e and w.group(1) == "0" and e.group(1) == "0" and not f
print(("pass" if ok else "FAIL") + f" (checker {w.group(1) if w else '?'} warnings, "
      f"{e.group(1) if e else '?'} errors, FMU {fmu.group(1) if fmu else '?'} messages"
      f"{', fatal' if f else ''}, rc {sys.argv[2]})")
EOF
}

# fmusim run: "pass (N rows)" or FAIL with rc
sim() {
    local out=$1; shift
    "${RUN[@]}" timeout 600 "$FMUSIM" --interface-type cs --output-file "$out" "$@" >"$out.log" 2>&1
    local rc=$?
    if [ $rc = 0 ] && [ -s "$out" ]; then echo "pass ($(($(wc -l <"$out") - 1)) rows)"
    else echo "FAIL (rc $rc: $(head -c 200 "$out.log" | tr '\n' ' '))"; fi
}

resume() {
    local fmu=$1 in=$2 w=$3
    # communication step 2^-10 s: fmusim computes the resumed run's times as 1 + k h, the full
    # run's as k h; with 1e-3 they differ in the last bit (so do the steps and the interpolated
    # inputs), with 2^-10 both are exact
    local g=(--output-interval 0.0009765625 --input-file "$in")
    sim "$w.A.csv" "${g[@]}" --stop-time 2 "$fmu" >/dev/null
    local b; b=$(sim "$w.B.csv" "${g[@]}" --stop-time 1 --final-fmu-state-file "$w.state" "$fmu")
    local c; c=$(sim "$w.C.csv" "${g[@]}" --start-time 1 --stop-time 2 \
        --initial-fmu-state-file "$w.state" "$fmu")
    case "$b$c" in *FAIL*) echo "FAIL (save: $b; resume: $c)"; return ;; esac
    "$PY" - "$w.A.csv" "$w.C.csv" "$w.state" <<'EOF'
import csv, os, sys
A = list(csv.reader(open(sys.argv[1])))[1:]
C = list(csv.reader(open(sys.argv[2])))[1:]
at = {r[0]: r for r in A}
first = C[0] == at.get(C[0][0])
tail = list(zip(A[1024:], C))
same = sum(a == c for a, c in tail)
worst = max((abs(float(x) - float(y)) / max(abs(float(x)), 1e-300)
             for a, c in tail for x, y in zip(a[1:], c[1:]) if x != y), default=0.0)
print(("pass" if first and same == len(tail) == len(C) else "FAIL") + f" (state {os.path.getsize(sys.argv[3])} bytes; first row "
      f"after resume {'identical' if first else 'DIFFERS'}; rows 1..2 s identical "
      f"{same}/{len(tail)}, largest relative difference {worst:.1e})")
EOF
}

status=0
printf '%s\n' "work directory: $WORK" "fmusim: $FMUSIM" "fmuCheck: $FMUCHECK" ""
while IFS= read -r fmu; do
    rel=${fmu#"$DIST"/}
    read -r fmi kind states < <(describe "$fmu")
    in=$WORK/in_$kind.csv
    w=$WORK/$(echo "$rel" | tr '/' '_')
    echo "== $rel (FMI $fmi, $kind)"
    if [ "$fmi" = 3 ]; then
        r1="n/a (the checker reads FMI 1.0 and 2.0 only)"; r2=$r1
    else
        r1=$(checker "$w.check.log" "$fmu")
        r2=$(checker "$w.check-input.log" -s 2 -h 1e-3 -n 0 -i "$in" "$fmu")
    fi
    r3=$(sim "$w.sim.csv" "$fmu")
    r4=$(sim "$w.sim-input.csv" --stop-time 2 --output-interval 1e-3 --input-file "$in" "$fmu")
    if [ "$states" = 1 ]; then r5=$(resume "$fmu" "$in" "$w")
    else r5="n/a (canSerializeFMUstate is false)"; fi
    printf '  %-26s %s\n' "fmuCheck default:" "$r1" "fmuCheck input CSV:" "$r2" \
        "fmusim default:" "$r3" "fmusim input CSV:" "$r4" "fmusim state resume:" "$r5"
    case "$r1$r2$r3$r4$r5" in *FAIL*) status=1 ;; esac
done < <(find "$DIST" -name '*.fmu' | sort)
echo
[ $status = 0 ] && echo "summary: every check passed" || echo "summary: some checks FAILED (logs in $WORK)"
exit $status
