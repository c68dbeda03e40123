#!/usr/bin/env bash
# Report.MarginsSectionAgreesWithFrozenBin: the report's "Robustness margins" section
# (docs/report.md) in a folder of its own:
#   1. tests/report/data/margins_small.toml (the Fig. 11 climb with margins on): margins.csv
#      and report.md's table agree with an independent computation from frozen.bin, frozen.idx
#      and runs.csv (tests/report/check_margins_report.py, numpy); so do margin_envelopes.csv,
#      the step table's margins, worst_designs.csv and the re-flown worst designs' frequency
#      responses (tests/report/check_margin_envelopes_report.py); index.html has the sections;
#      a second report of the store is byte-identical (the re-flights are deterministic).
#   2. tests/report/data/margins_comparison.toml (ARS-LQR with margins against AN-NDI): the
#      same, and the comparison's margin rows.
#   3. Worst designs not drawn, with their reason: a sequential-structure store
#      (tests/report/data/margins_sequential.toml), a changed campaign.toml, one whose aircraft
#      cannot be found from the working directory.
#   4. campaigns/smoke.toml (margins off): none of the margins files, sections or columns.
#
#   tests/report/margins_report_test.sh /path/to/icestab      (from the source root)
set -euo pipefail

icestab="${1:?usage: margins_report_test.sh ICESTAB_EXECUTABLE}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
python=/usr/bin/python3
tmp="$(mktemp -d "${TMPDIR:-/tmp}/icestab-margins-test.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

run() {  # CAMPAIGN OUT: the runs and their report, without figures (not what is tested here)
  ICESTAB_PYTHON=/bin/false "$icestab" run "$1" --out "$2" --threads 2 >"$tmp/run.log" 2>&1 || {
    cat "$tmp/run.log" >&2; echo "FAIL: icestab run $1" >&2; exit 1; }
}

# 1. Margins on.
run tests/report/data/margins_small.toml "$tmp/small"
"$python" tests/report/check_margins_report.py "$tmp/small" "$tmp/small/report"
"$python" tests/report/check_margin_envelopes_report.py "$tmp/small" "$tmp/small/report"
for h in "Robustness margins" "Margin envelopes over frozen time" "Worst design per group"; do
  grep -q "<h2>$h</h2>" "$tmp/small/report/index.html" || {
    echo "FAIL: index.html has no $h section" >&2; exit 1; }
done
ICESTAB_PYTHON=/bin/false "$icestab" report "$tmp/small" --out "$tmp/small_again" >/dev/null 2>&1
for f in "$tmp/small/report"/*.csv "$tmp/small/report/report.md"; do
  cmp -s "$f" "$tmp/small_again/$(basename "$f")" || {
    echo "FAIL: a second report differs in $(basename "$f")" >&2; exit 1; }
done
echo "margins_small: a second report is byte-identical"

# 2. Margins in the controller comparison.
run tests/report/data/margins_comparison.toml "$tmp/cmp"
"$python" tests/report/check_margins_report.py "$tmp/cmp" "$tmp/cmp/report"
"$python" tests/report/check_margin_envelopes_report.py "$tmp/cmp" "$tmp/cmp/report"

# 3. Worst designs that are not drawn, each with its reason (and the rest of the report intact):
#    a sequential structure; a campaign.toml that is not the store's; one that cannot be loaded
#    (the aircraft path resolves neither from the working directory nor from the store).
not_drawn() {  # REPORT_DIR WHAT: every worst design is listed, none drawn, the reason says WHAT
  "$python" - "$1/worst_designs.csv" "$1/worst_design_response.csv" "$2" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1], newline="", encoding="utf-8")))
response = list(csv.DictReader(open(sys.argv[2], newline="", encoding="utf-8")))
bad = [r for r in rows if r["drawn"] != "0" or sys.argv[3] not in r["reason"]]
if not rows or bad or response:
    sys.exit(f"FAIL: {sys.argv[1]}: expected every worst design not drawn because of "
             f"'{sys.argv[3]}', got {[(r['drawn'], r['reason']) for r in rows]} and "
             f"{len(response)} response rows")
print(f"{len(rows)} worst designs listed, not drawn: {rows[0]['reason'][:90]}")
PY
}
run tests/report/data/margins_sequential.toml "$tmp/seq"
"$python" tests/report/check_margins_report.py "$tmp/seq" "$tmp/seq/report"
not_drawn "$tmp/seq/report" "the sequential structure's loop is not drawn"
cp -r "$tmp/small" "$tmp/changed"
echo "# changed after the run" >>"$tmp/changed/campaign.toml"
ICESTAB_PYTHON=/bin/false "$icestab" report "$tmp/changed" >/dev/null 2>&1
"$python" tests/report/check_margins_report.py "$tmp/changed" "$tmp/changed/report" >/dev/null
not_drawn "$tmp/changed/report" "campaign.toml is not the campaign of this store"
mkdir "$tmp/elsewhere"
mv "$tmp/small" "$tmp/elsewhere/small"
(cd "$tmp/elsewhere" && ICESTAB_PYTHON=/bin/false "$icestab" report small >/dev/null 2>&1)
not_drawn "$tmp/elsewhere/small/report" "campaign.toml could not be loaded to re-fly the run"

# 4. Margins off: the report is as it was before the sections.
run campaigns/smoke.toml "$tmp/smoke"
for f in margins.csv margin_envelopes.csv worst_designs.csv worst_design_response.csv \
         worst_design_loops.csv; do
  if [[ -e "$tmp/smoke/report/$f" ]]; then echo "FAIL: smoke report has $f" >&2; exit 1; fi
done
if grep -q "Robustness margins\|Margin envelopes\|Worst design\|worst PM" \
    "$tmp/smoke/report/report.md" "$tmp/smoke/report/index.html"; then
  echo "FAIL: smoke report has a margins section or column" >&2; exit 1
fi
if head -1 "$tmp/smoke/report/step_table.csv" | grep -q worst_pm_deg; then
  echo "FAIL: smoke step_table.csv has margins columns" >&2; exit 1
fi
echo "smoke (margins off): no margins section, table or column"
