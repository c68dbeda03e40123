#!/usr/bin/env bash
# Report.TrueLoopSectionsAgreeWithRunsCsv: the report's sections on a plant apart from its design
# model (docs/report.md, "True loop"), in a folder of its own:
#   1. tests/report/data/robust_small.toml (design models exact and none): the three sections
#      and their CSVs agree with an independent computation from runs.csv and manifest.json
#      (tests/report/check_true_loop_report.py, numpy); the true-loop figures are drawn; a
#      second `icestab report` of the store writes the same bytes (CSVs, report.md, index.html,
#      every SVG and PDF; the alpha shapes the same edges).
#   2. tests/report/data/robust_no_exact.toml (none and 0.5κ): the report says the scenario
#      has no exact design model instead of a penalty table.
#   3. campaigns/smoke.toml (the plant is the design model): none of the new sections, CSVs
#      or figures.
#
#   tests/report/true_loop_report_test.sh /path/to/icestab      (from the source root)
set -euo pipefail

icestab="${1:?usage: true_loop_report_test.sh ICESTAB_EXECUTABLE}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
python=/usr/bin/python3
tmp="$(mktemp -d "${TMPDIR:-/tmp}/icestab-true-loop-test.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

run() {  # CAMPAIGN OUT
  "$icestab" run "$1" --out "$2" --threads 2 >"$tmp/run.log" 2>&1 || {
    cat "$tmp/run.log" >&2; echo "FAIL: icestab run $1" >&2; exit 1; }
}

# 1. Exact against none.
run tests/report/data/robust_small.toml "$tmp/small"
"$python" tests/report/check_true_loop_report.py "$tmp/small" "$tmp/small/report"
"$python" - "$tmp/small/report" <<'PY'
import json, os, sys
report = sys.argv[1]
names = [e["name"] for e in json.load(open(os.path.join(report, "figures", "figures.json")))]
missing = [n for n in ("envelope_true_abscissa", "envelope_true_margin", "eigen_clouds_true")
           if n not in names]
if missing:
    sys.exit(f"FAIL: true-loop figures missing from figures.json: {missing} (have {names})")
print("true-loop figures drawn:", ", ".join(n for n in names if "true" in n))
PY
"$icestab" report "$tmp/small" --out "$tmp/small/report_again" >"$tmp/report.log" 2>&1 || {
  cat "$tmp/report.log" >&2; echo "FAIL: icestab report" >&2; exit 1; }
"$python" - "$tmp/small/report" "$tmp/small/report_again" <<'PY'
# Every file byte-identical, except the alpha shapes: their edge order follows CGAL's
# Alpha_shape_2, which orders edges by face handle (an address), so it varies from process to
# process in the existing alpha_shapes.csv as well (src/analysis/hull.cpp); those are compared
# as sets of edges.
import csv, filecmp, os, sys
a, b = sys.argv[1:]
names = sorted(os.path.relpath(os.path.join(d, f), a) for d, _, fs in os.walk(a) for f in fs)
again = sorted(os.path.relpath(os.path.join(d, f), b) for d, _, fs in os.walk(b) for f in fs)
if names != again:
    sys.exit(f"FAIL: the second report has other files: {sorted(set(names) ^ set(again))}")
def edges(path):
    rows = list(csv.DictReader(open(path, newline="", encoding="utf-8")))
    return sorted(tuple(v for k, v in r.items() if k != "edge") for r in rows)
bad = [n for n in names if not (edges(os.path.join(a, n)) == edges(os.path.join(b, n))
       if n.endswith("alpha_shapes.csv") else filecmp.cmp(os.path.join(a, n), os.path.join(b, n), shallow=False))]
if bad:
    sys.exit(f"FAIL: a second report of the same store differs in {bad}")
print(f"a second report of the same store: {len(names)} files identical (alpha shapes as edge sets)")
PY

# 2. No exact design model in the scenario.
run tests/report/data/robust_no_exact.toml "$tmp/no_exact"
"$python" tests/report/check_true_loop_report.py "$tmp/no_exact" "$tmp/no_exact/report"
grep -q "robust_no_exact: no variant with the exact design model" "$tmp/no_exact/report/report.md" || {
  echo "FAIL: report.md does not say that robust_no_exact has no exact design model" >&2; exit 1; }

# 3. The plant is the design model: the report is as it was before these sections.
run campaigns/smoke.toml "$tmp/smoke"
fail=0
for f in true_vs_believed.csv believed_holds_true_fails.csv design_model_penalty.csv \
         true_envelopes.csv true_groups.csv true_clouds.csv true_hulls.csv \
         figures/envelope_true_margin.svg figures/eigen_clouds_true.svg; do
  if [[ -e "$tmp/smoke/report/$f" ]]; then echo "FAIL: smoke report has $f" >&2; fail=1; fi
done
for heading in "True loop beside the believed one" "Design model against the exact one" \
               "Believed certificate holds, true one fails"; do
  if grep -q "$heading" "$tmp/smoke/report/report.md" "$tmp/smoke/report/index.html"; then
    echo "FAIL: smoke report has the section '$heading'" >&2; fail=1
  fi
done
((fail == 0)) || exit 1
echo "smoke (plant = design model): no true-loop section, table or figure"
