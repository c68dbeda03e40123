#!/usr/bin/env bash
# Report.MarginsSectionAgreesWithFrozenBin: the report's "Robustness margins" section
# (docs/report.md) in a folder of its own:
#   1. tests/report/data/margins_small.toml (the Fig. 11 climb with margins on): margins.csv
#      and report.md's table agree with an independent computation from frozen.bin, frozen.idx
#      and runs.csv (tests/report/check_margins_report.py, numpy); index.html has the section.
#   2. campaigns/smoke.toml (margins off): no margins.csv and no such section.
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
grep -q "<h2>Robustness margins</h2>" "$tmp/small/report/index.html" || {
  echo "FAIL: index.html has no Robustness margins section" >&2; exit 1; }

# 2. Margins off: the report is as it was before the section.
run campaigns/smoke.toml "$tmp/smoke"
if [[ -e "$tmp/smoke/report/margins.csv" ]]; then echo "FAIL: smoke report has margins.csv" >&2; exit 1; fi
if grep -q "Robustness margins" "$tmp/smoke/report/report.md" "$tmp/smoke/report/index.html"; then
  echo "FAIL: smoke report has the Robustness margins section" >&2; exit 1
fi
echo "smoke (margins off): no margins section or table"
