#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Open an icestab report page in headless Chromium and check that every figure loaded.

    /usr/bin/python3 tools/check_report_html.py REPORT_DIR/index.html [--expect N]
        [--chromium PATH] [--timeout SECONDS] [--keep]

A copy of the page (in a fresh temporary directory beside nothing else; the original is not
touched) gets a small script injected at the top of <head>: it records window errors (script
errors and failed resource loads), unhandled promise rejections and console.error calls from
the start, and after the load event measures every top-level <svg> and every <img>, <object>,
<embed>, <iframe> and <canvas>: rendered width and height > 0 (getBoundingClientRect), an
<img> also complete with naturalWidth > 0, an <svg> with drawable content. It writes the
verdict as JSON into <pre id="icestab-check">. Chromium runs headless with a fresh profile,
--virtual-time-budget, --dump-dom and --enable-logging=stderr; the script parses the verdict
from the dumped DOM and also fails on "Uncaught" or error-level console lines in Chromium's log.

Expected figure count: --expect N, else the number of entries of figures/figures.json beside
the page when that file exists; the page must show at least that many figures (and at least
one).

Exit 0 with "N figures loaded, 0 console errors"; 1 with the reasons; 2 on bad arguments or
when Chromium cannot be run.
"""

import argparse
import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

MARK = "icestab-check"

PROBE = r"""<meta charset="utf-8"><script>/*icestab-check*/(function () {
  var errors = [];
  function text(x) {
    try { return (x && x.stack) ? String(x.stack) : (typeof x === "string" ? x : JSON.stringify(x)); }
    catch (e) { return String(x); }
  }
  window.addEventListener("error", function (ev) {
    var t = ev.target;
    if (t && t !== window && (t.src || t.href || t.data)) {
      errors.push("failed to load " + (t.tagName || "?").toLowerCase() + " " + (t.src || t.href || t.data));
    } else {
      errors.push((ev.message || "uncaught error") + (ev.filename ? " at " + ev.filename + ":" + ev.lineno : ""));
    }
  }, true);
  window.addEventListener("unhandledrejection", function (ev) {
    errors.push("unhandled rejection " + text(ev.reason));
  });
  var origError = console.error;
  console.error = function () {
    var parts = [];
    for (var i = 0; i < arguments.length; i++) parts.push(text(arguments[i]));
    errors.push("console.error " + parts.join(" "));
    if (origError) origError.apply(console, arguments);
  };
  function describe(el) {
    var d = el.tagName.toLowerCase();
    if (el.id) d += "#" + el.id;
    var fig = el.closest ? el.closest("figure, [id]") : null;
    if (fig && fig !== el && fig.id) d += " in #" + fig.id;
    return d;
  }
  function measure() {
    var figures = [];
    var nodes = document.querySelectorAll("svg, img, object, embed, iframe, canvas");
    for (var i = 0; i < nodes.length; i++) {
      var el = nodes[i];
      var tag = el.tagName.toLowerCase();
      if (tag === "svg" && el.parentElement && el.parentElement.closest("svg")) continue;
      var r = el.getBoundingClientRect();
      var f = {tag: tag, what: describe(el), width: r.width, height: r.height, ok: r.width > 0 && r.height > 0, why: ""};
      if (!f.ok) f.why = "rendered size " + r.width + " x " + r.height;
      if (tag === "img") {
        f.natural = el.naturalWidth;
        if (!el.complete || !(el.naturalWidth > 0)) { f.ok = false; f.why += (f.why ? "; " : "") + "image not loaded"; }
      }
      if (tag === "svg") {
        var items = el.querySelectorAll("path, use, text, rect, circle, line, polyline, polygon, image, ellipse").length;
        f.items = items;
        var bbox = null;
        try { bbox = el.getBBox(); } catch (e) { bbox = null; }
        if (!items || !bbox || !(bbox.width > 0 && bbox.height > 0)) { f.ok = false; f.why += (f.why ? "; " : "") + "no drawable content"; }
      }
      figures.push(f);
    }
    var out = document.getElementById("icestab-check");
    if (!out) { out = document.createElement("pre"); out.id = "icestab-check"; (document.body || document.documentElement).appendChild(out); }
    out.style.display = "none";
    out.textContent = JSON.stringify({figures: figures, errors: errors, title: document.title});
  }
  // Measure soon after load, and again later so that late errors are in the verdict too.
  window.addEventListener("load", function () {
    setTimeout(measure, 50); setTimeout(measure, 1500); setTimeout(measure, 4000);
  });
})();</script>"""


def inject(page):
    """The page with PROBE as the first element of <head> (or of the document)."""
    m = re.search(r"<head\b[^>]*>", page, re.I)
    if m:
        return page[:m.end()] + PROBE + page[m.end():]
    m = re.search(r"<html\b[^>]*>", page, re.I)
    if m:
        return page[:m.end()] + "<head>" + PROBE + "</head>" + page[m.end():]
    m = re.search(r"<!doctype[^>]*>", page, re.I)
    at = m.end() if m else 0
    return page[:at] + PROBE + page[at:]


def find_chromium(explicit):
    for c in ([explicit] if explicit else []) + ["chromium", "chromium-browser", "google-chrome",
                                                 "google-chrome-stable", "chrome"]:
        p = shutil.which(c) if c else None
        if p:
            return p
    return None


CONSOLE_LINE = re.compile(r":(INFO|WARNING|ERROR|FATAL|VERBOSE\d*):CONSOLE[(:]\d+\)?\] \"(.*)\", source: (.*)$")


def console_errors(log):
    """Page console lines in Chromium's log that are errors ("Uncaught ..." or error level)."""
    bad = []
    for line in log.splitlines():
        m = CONSOLE_LINE.search(line)
        if m:
            level, msg, src = m.groups()
            if "Uncaught" in msg or level in ("ERROR", "FATAL"):
                bad.append((msg, src.strip()))
        elif "Uncaught" in line:
            bad.append((line.strip(), ""))
    return bad


def main(argv):
    ap = argparse.ArgumentParser(description="Check an icestab report page in headless Chromium.")
    ap.add_argument("page", help="REPORT_DIR/index.html")
    ap.add_argument("--expect", type=int, default=None,
                    help="figures the page must show (default: entries of figures/figures.json)")
    ap.add_argument("--chromium", default=os.environ.get("ICESTAB_CHROMIUM"), help="browser binary")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds for the browser run")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args(argv[1:])

    page_path = os.path.abspath(args.page)
    if not os.path.isfile(page_path):
        print(f"check_report_html: {args.page}: no such file", file=sys.stderr)
        return 1
    expect = args.expect
    manifest = os.path.join(os.path.dirname(page_path), "figures", "figures.json")
    if expect is None and os.path.isfile(manifest):
        try:
            with open(manifest, encoding="utf-8") as f:
                expect = len(json.load(f))
        except (OSError, ValueError) as e:
            print(f"check_report_html: {manifest}: unreadable ({e})", file=sys.stderr)
            return 1
    chromium = find_chromium(args.chromium)
    if not chromium:
        print("check_report_html: Chromium not found (apt-get install chromium)", file=sys.stderr)
        return 2

    with open(page_path, encoding="utf-8", errors="replace") as f:
        page = f.read()
    tmp = tempfile.mkdtemp(prefix="icestab-check-")
    try:
        # Only the page is copied; a <base> keeps its relative links (if any) resolving
        # against the original folder.
        copy = os.path.join(tmp, "index.html")
        probed = inject(page)
        base = "file://" + os.path.dirname(page_path).rstrip("/") + "/"
        if not re.search(r"<base\b", probed, re.I):
            probed = probed.replace(PROBE, PROBE + f'<base href="{html.escape(base)}">', 1)
        with open(copy, "w", encoding="utf-8") as f:
            f.write(probed)
        profile = os.path.join(tmp, "profile")
        os.mkdir(profile)
        cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--disable-extensions", "--disable-default-apps",
               "--mute-audio", "--hide-scrollbars", "--window-size=1280,2000",
               f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
               "--virtual-time-budget=5000", "--dump-dom", "file://" + copy]
        try:
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  timeout=args.timeout, env=dict(os.environ, HOME=tmp))
        except subprocess.TimeoutExpired:
            print(f"check_report_html: Chromium did not finish in {args.timeout:g} s", file=sys.stderr)
            return 2
        dom = proc.stdout.decode("utf-8", "replace")
        log = proc.stderr.decode("utf-8", "replace")
        m = re.search(r'<pre id="icestab-check"[^>]*>(.*?)</pre>', dom, re.S)
        if not m:
            tail = "\n".join(log.strip().splitlines()[-15:])
            print(f"check_report_html: no verdict in the dumped page (Chromium exit {proc.returncode}; "
                  f"did the page load, or does it block inline scripts?)\n{tail}", file=sys.stderr)
            return 2 if proc.returncode else 1
        verdict = json.loads(html.unescape(m.group(1)))
    finally:
        if args.keep:
            print(f"check_report_html: kept {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    figures = verdict.get("figures", [])
    errors = list(verdict.get("errors", []))
    for msg, src in console_errors(log):  # the ones the probe did not see
        core = re.sub(r"^Uncaught (\(in promise\) )?", "", msg)
        if not any(core in x for x in errors):
            errors.append("Chromium log: " + msg + (f" ({src})" if src else ""))
    problems = []
    bad = [f for f in figures if not f.get("ok")]
    for f in bad:
        problems.append(f"figure {f.get('what')} not rendered: {f.get('why')}")
    loaded = len(figures) - len(bad)
    if not figures:
        problems.append("the page has no figures")
    if expect is not None and len(figures) < expect:
        problems.append(f"the page shows {len(figures)} figures, figures.json lists {expect}")
    for e in errors:
        problems.append("console error: " + e)
    summary = f"{loaded} figures loaded, {len(errors)} console errors"
    if problems:
        print(f"check_report_html: FAIL: {summary}", file=sys.stderr)
        for p in problems:
            print("  " + p, file=sys.stderr)
        return 1
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
