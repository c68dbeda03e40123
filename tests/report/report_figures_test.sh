#!/usr/bin/env bash
# Report.HtmlOpensInHeadlessChromium: run the smoke campaign (which writes its report, figures
# and index.html), check that every figure of the standard set was drawn (SVG and PDF, listed
# in figures.json), then open index.html in headless Chromium (tools/check_report_html.py):
# every figure must render with a non-zero size and the page must log no console errors.
#
#   tests/report/report_figures_test.sh /path/to/icestab      (from the source root)
set -euo pipefail

icestab="${1:?usage: report_figures_test.sh ICESTAB_EXECUTABLE}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
python=/usr/bin/python3

if ! command -v chromium >/dev/null 2>&1; then
  echo "SKIP: chromium is not installed (tools/icestab-dev installs it)" >&2
  exit 77
fi

tmp="$(mktemp -d "${TMPDIR:-/tmp}/icestab-report-test.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

check_report() {  # REPORT_DIR EXPECTED_FIGURES...
report="$1"
shift
expected="$*"

fail=0
[[ -f "$report/index.html" ]] || { echo "FAIL: $report/index.html was not written" >&2; fail=1; }
[[ -f "$report/figures/figures.json" ]] || { echo "FAIL: $report/figures/figures.json was not written" >&2; fail=1; }
if ((fail)); then tail -n 20 "$tmp/run.log" >&2; exit 1; fi

"$python" - "$report" $expected <<'PY' || exit 1
import json, os, sys
report, expected = sys.argv[1], sys.argv[2:]
entries = json.load(open(os.path.join(report, "figures", "figures.json"), encoding="utf-8"))
names = [e.get("name") for e in entries]
bad = []
for e in entries:
    for key in ("name", "title", "caption"):
        if not isinstance(e.get(key), str) or not e[key]:
            bad.append(f"figures.json entry {e!r} has no {key}")
for n in expected:
    if n not in names:
        bad.append(f"figure {n} missing from figures.json")
for n in names:
    for ext in (".svg", ".pdf"):
        p = os.path.join(report, "figures", n + ext)
        if not os.path.isfile(p) or os.path.getsize(p) == 0:
            bad.append(f"{p} missing or empty")
page = open(os.path.join(report, "index.html"), encoding="utf-8").read()
if page.count("<svg") < len(names):
    bad.append(f"index.html has {page.count('<svg')} <svg> elements for {len(names)} figures")
for b in bad:
    print("FAIL: " + b, file=sys.stderr)
if bad:
    sys.exit(1)
print(f"{len(names)} figures in figures.json: {', '.join(names)}")
PY

"$python" tools/check_report_html.py "$report/index.html" --expect "$(wc -w <<<"$expected")"
}

"$icestab" run campaigns/smoke.toml --out "$tmp/smoke" >"$tmp/run.log" 2>&1 || {
  cat "$tmp/run.log" >&2; echo "FAIL: icestab run campaigns/smoke.toml" >&2; exit 1; }
# The smoke campaign records every frozen time and two time series: every figure applies.
check_report "$tmp/smoke/report" envelope_abscissa envelope_lambda envelope_margin \
  fraction_stable eigen_clouds step_cost stability_map timeseries

# Two controllers: the comparison figures are drawn too.
"$icestab" run campaigns/smoke_comparison.toml --out "$tmp/cmp" >"$tmp/run.log" 2>&1 || {
  cat "$tmp/run.log" >&2; echo "FAIL: icestab run campaigns/smoke_comparison.toml" >&2; exit 1; }
check_report "$tmp/cmp/report" envelope_abscissa envelope_lambda envelope_margin \
  fraction_stable eigen_clouds stability_map timeseries controller_overlay controller_metrics \
  an_ndi_adaptation
