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
#   4. The envelope of ln σ_max(Φ(t + W, t)) over window start (ltv_window_envelope.csv,
#      "Window growth over time") against the store's ltv_windows.bin decoded independently
#      (tests/report/check_ltv_window_envelope.py, which also checks every series' maximum
#      against runs.csv's ltv_max_window_growth); its figure drawn (tools/report_figures.py).
#   5. Damaged series files (ltv_windows.bin truncated, an index length that is no series, a
#      series' count changed, ltv_windows.bin deleted): `icestab report` exits non-zero naming
#      the file, and writes no envelope.
#   6. A store as written before the series were kept (no manifest "ltv_windows", no
#      ltv_windows.*): reported, the section saying the series is absent, no envelope file.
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

# 4. The envelope from the stored series, and its figure.
"$python" tests/report/check_ltv_window_envelope.py "$tmp/small" "$tmp/small/report"
grep -q "<h2>Window growth over time</h2>" "$tmp/small/report/index.html" || {
  echo "FAIL: index.html has no Window growth over time section" >&2; exit 1; }
"$icestab" report "$tmp/small" --out "$tmp/small_figures" >"$tmp/fig.log" 2>&1 || {
  cat "$tmp/fig.log" >&2; echo "FAIL: icestab report with figures" >&2; exit 1; }
"$python" - "$tmp/small_figures" <<'PY'
import json, os, sys
report = sys.argv[1]
names = [e["name"] for e in json.load(open(os.path.join(report, "figures", "figures.json")))]
svg = os.path.join(report, "figures", "ltv_window_envelope.svg")
if "ltv_window_envelope" not in names or not os.path.getsize(svg):
    sys.exit(f"FAIL: no ltv_window_envelope figure ({names})")
text = open(svg, encoding="utf-8").read()
if "window start t (s)" not in text:
    sys.exit("FAIL: the ltv_window_envelope figure has no window-start axis")
if 'id="fig-ltv_window_envelope"' not in open(os.path.join(report, "index.html"), encoding="utf-8").read():
    sys.exit("FAIL: index.html does not show the ltv_window_envelope figure")
print("ltv_window_envelope figure drawn and shown in index.html")
PY

# 5. Damaged series files: an error naming the file, never zeros.
damage() {  # NAME COMMAND...: a copy of the store damaged by COMMAND (run in it), then reported
  local d="$tmp/damaged_$1"
  shift
  cp -r "$tmp/small" "$d"
  rm -rf "$d/report"
  (cd "$d" && "$@")
  if ICESTAB_PYTHON=/bin/false "$icestab" report "$d" >"$tmp/damaged.log" 2>&1; then
    echo "FAIL: the report of $d (damaged series) succeeded" >&2; exit 1
  fi
  grep -q "$d/ltv_windows\.\(bin\|idx\)" "$tmp/damaged.log" || {
    cat "$tmp/damaged.log" >&2; echo "FAIL: the error for $d does not name the series file" >&2; exit 1; }
  if [[ -e "$d/report/ltv_window_envelope.csv" ]]; then
    echo "FAIL: a damaged store's report wrote ltv_window_envelope.csv" >&2; exit 1
  fi
  echo "damaged ($(head -c 160 "$tmp/damaged.log"))"
}
damage truncated truncate -s -16 ltv_windows.bin
damage size_mismatch sed -i '2s/,[0-9]*$/,263/' ltv_windows.idx
damage count "$python" -c '
b = bytearray(open("ltv_windows.bin", "rb").read()); b[4] += 1
open("ltv_windows.bin", "wb").write(b)'
damage missing rm ltv_windows.bin

# 6. A store written before the series were kept.
old="$tmp/before_series"
cp -r "$tmp/small" "$old"
rm -rf "$old/report" "$old/ltv_windows.bin" "$old/ltv_windows.idx"
"$python" - "$old/manifest.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
del m["ltv_windows"]
json.dump(m, open(sys.argv[1], "w"), indent=2)
PY
ICESTAB_PYTHON=/bin/false "$icestab" report "$old" >"$tmp/old.log" 2>&1 || {
  cat "$tmp/old.log" >&2; echo "FAIL: the report of a store without series failed" >&2; exit 1; }
grep -q "The window series is absent" "$old/report/report.md" || {
  echo "FAIL: report.md does not say the window series is absent" >&2; exit 1; }
if [[ -e "$old/report/ltv_window_envelope.csv" ]]; then
  echo "FAIL: a store without series has ltv_window_envelope.csv" >&2; exit 1
fi
cmp -s "$old/report/ltv_groups.csv" "$tmp/small/report/ltv_groups.csv" || {
  echo "FAIL: ltv_groups.csv of the store without series differs" >&2; exit 1; }
echo "before the series: reported, the envelope said absent"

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
for f in ltv_groups.csv ltv_disagreements.csv ltv_window_envelope.csv; do
  if [[ -e "$tmp/smoke/report/$f" ]]; then echo "FAIL: smoke report has $f" >&2; exit 1; fi
done
if grep -q "time-varying\|LTV\|worst r " "$tmp/smoke/report/report.md" "$tmp/smoke/report/index.html"; then
  echo "FAIL: smoke report has a time-varying section or column" >&2; exit 1
fi
for f in ltv_windows.bin ltv_windows.idx; do
  if [[ -e "$tmp/smoke/$f" ]]; then echo "FAIL: smoke store has $f" >&2; exit 1; fi
done
if grep -q '"ltv_windows"' "$tmp/smoke/manifest.json"; then
  echo "FAIL: smoke manifest names a window series format" >&2; exit 1
fi
if head -1 "$tmp/smoke/report/step_table.csv" | grep -q ltv_; then
  echo "FAIL: smoke step_table.csv has time-varying columns" >&2; exit 1
fi
echo "smoke (ltv off): no time-varying section, table or column"
