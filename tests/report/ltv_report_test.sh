#!/usr/bin/env bash
# Report.LtvSectionsAgreeWithRunsCsv: the report's "Frozen time against time-varying" sections,
# the step table's time-varying columns and report.require_ltv_certificate (docs/report.md):
#   1. tests/report/data/ltv_small.toml ([analysis] ltv = true, [report]
#      require_ltv_certificate = true): ltv_groups.csv, ltv_disagreements.csv, report.md's
#      tables, step_table.csv's columns and the recommendation agree with an independent
#      computation from runs.csv and campaign.toml (tests/report/check_ltv_report.py, numpy);
#      index.html has the sections; a second report is byte-identical.
#   2. The same store with the requirement switched off in its campaign.toml: the
#      recommendation without it, checked the same way.
#   3. campaigns/smoke.toml (ltv off): none of the files, sections or columns.
#
#   tests/report/ltv_report_test.sh /path/to/icestab      (from the source root)
set -euo pipefail

icestab="${1:?usage: ltv_report_test.sh ICESTAB_EXECUTABLE}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
python=/usr/bin/python3
tmp="$(mktemp -d "${TMPDIR:-/tmp}/icestab-ltv-test.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

run() {  # CAMPAIGN OUT: the runs and their report, without figures (not what is tested here)
  ICESTAB_PYTHON=/bin/false "$icestab" run "$1" --out "$2" --threads 2 >"$tmp/run.log" 2>&1 || {
    cat "$tmp/run.log" >&2; echo "FAIL: icestab run $1" >&2; exit 1; }
}

# 1. The analysis on, the certificate required.
run tests/report/data/ltv_small.toml "$tmp/small"
"$python" tests/report/check_ltv_report.py "$tmp/small" "$tmp/small/report"
for h in "Frozen time against time-varying" \
         "Frozen-time certificates hold, time-varying one does not (and the reverse)"; do
  grep -q "<h2>$h</h2>" "$tmp/small/report/index.html" || {
    echo "FAIL: index.html has no $h section" >&2; exit 1; }
done
ICESTAB_PYTHON=/bin/false "$icestab" report "$tmp/small" --out "$tmp/small_again" >/dev/null 2>&1
for f in "$tmp/small/report"/*.csv "$tmp/small/report/report.md"; do
  cmp -s "$f" "$tmp/small_again/$(basename "$f")" || {
    echo "FAIL: a second report differs in $(basename "$f")" >&2; exit 1; }
done
echo "ltv_small: a second report is byte-identical"

# 2. The requirement off (the store's campaign.toml edited; the report reads the key from it).
cp -r "$tmp/small" "$tmp/free"
sed -i 's/^require_ltv_certificate = true/require_ltv_certificate = false/' "$tmp/free/campaign.toml"
ICESTAB_PYTHON=/bin/false "$icestab" report "$tmp/free" >/dev/null 2>&1
"$python" tests/report/check_ltv_report.py "$tmp/free" "$tmp/free/report"
if grep -q "require_ltv_certificate" "$tmp/free/report/report.md" "$tmp/free/report/recommendations.csv"; then
  echo "FAIL: the report names the requirement when it is off" >&2; exit 1
fi

# 3. The analysis off: the report is as it was before the sections.
run campaigns/smoke.toml "$tmp/smoke"
for f in ltv_groups.csv ltv_disagreements.csv; do
  if [[ -e "$tmp/smoke/report/$f" ]]; then echo "FAIL: smoke report has $f" >&2; exit 1; fi
done
if grep -q "time-varying\|LTV\|worst r " "$tmp/smoke/report/report.md" "$tmp/smoke/report/index.html"; then
  echo "FAIL: smoke report has a time-varying section or column" >&2; exit 1
fi
if head -1 "$tmp/smoke/report/step_table.csv" | grep -q ltv_; then
  echo "FAIL: smoke step_table.csv has time-varying columns" >&2; exit 1
fi
echo "smoke (ltv off): no time-varying section, table or column"
