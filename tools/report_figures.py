#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Draw the figures of an icestab report.

    /usr/bin/python3 tools/report_figures.py REPORT_DIR [RESULTS_DIR]

`icestab report` computes every number and writes the CSV tables into REPORT_DIR; this script
only draws them (it computes no statistics: quantiles, means, ratios and hulls are plotted as
the CSVs give them). It writes REPORT_DIR/figures/<name>.svg and <name>.pdf for each figure it
can draw and REPORT_DIR/figures/figures.json = [{"name", "title", "caption"}, ...] in display
order. A figure whose input is missing or empty is skipped (and named on stderr); a missing
optional file is never an error. The true-loop figures (envelope_true_*, eigen_clouds_true) are
drawn when the report wrote true_envelopes.csv / true_clouds.csv (a store whose plant is apart
from its design model) and are not named otherwise; ltv_window_envelope likewise when it wrote
ltv_window_envelope.csv (a store with the time-varying analysis' window series). RESULTS_DIR (optional) gives the recorded time series
(RESULTS_DIR/timeseries/run_*.csv), the run labels (runs.csv) and manifest.json (whether
the campaign perturbs α or w).

Output is deterministic: the same CSVs give byte-identical SVG and PDF files (fixed figure
sizes, fixed per-figure svg.hashsalt so ids do not collide when the SVGs are inlined into one
page, no dates). ICESTAB_FIGURES_TIMING=1 prints the CPU time of each figure on stderr.

Exit status: 0 when every drawable figure was written (skipped figures included), 1 when a
figure failed with an error (the others are still written), 2 on bad arguments.
"""

import csv
import glob
import json
import math
import os
import re
import sys
import time
import traceback

os.environ["SOURCE_DATE_EPOCH"] = "0"  # PDF dates, before matplotlib is imported

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Polygon  # noqa: E402
from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter  # noqa: E402

# Figures in display order (also the set of files this script owns in figures/).
FIGURES = [
    "envelope_abscissa",
    "envelope_lambda",
    "envelope_margin",
    "fraction_stable",
    "eigen_clouds",
    "envelope_true_abscissa",
    "envelope_true_margin",
    "eigen_clouds_true",
    "margin_envelope_pm_e",
    "margin_envelope_pm_t",
    "margin_envelope_delay_e",
    "margin_envelope_delay_t",
    "margin_envelope_disk_alpha",
    "worst_design_nyquist",
    "ltv_window_envelope",
    "step_cost",
    "stability_map",
    "timeseries",
    "controller_overlay",
    "controller_metrics",
    "an_ndi_adaptation",
]

MAX_PANELS = 12        # envelope small multiples
MAX_GROUP_PANELS = 9   # eigenvalue clouds, stability map
MAX_STEPS_PER_PANEL = 3
MAX_TIMESERIES = 10
RASTER_POINTS = 5000   # eigenvalue scatters with more points are embedded as images
ZOOM_RE = 1.0          # 1/s: the eigenvalue zoom panel shows Re λ ≥ −ZOOM_RE
PREFERRED_STEPS = 3    # the paper's default N

plt.rcParams.update({
    "font.family": "DejaVu Sans",
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.2,
    "figure.dpi": 100,
    "savefig.dpi": 120,      # only for rasterized artists
    "savefig.bbox": None,    # fixed figure size
    "svg.fonttype": "none",  # text stays text: small, selectable, deterministic
    "svg.image_inline": True,
    "pdf.fonttype": 42,
    "pdf.compression": 6,
    "path.simplify": True,
    "axes.unicode_minus": True,
})

PALETTE = plt.get_cmap("tab10").colors
CLOSED_COLOR = "#1f77b4"
OPEN_COLOR = "#ff7f0e"
STABLE_COLOR = "#2ca02c"
UNSTABLE_COLOR = "#d62728"
BELIEVED_COLOR = CLOSED_COLOR  # the design model's loop (what the controller certifies)
TRUE_COLOR = "#d62728"         # the applied gain on the plant


# ---------------------------------------------------------------------------------------------
# Reading


def read_csv(path):
    """Rows as dicts, [] for a header-only file, None when the file does not exist."""
    if not os.path.isfile(path):
        return None
    with open(path, newline="", encoding="utf-8") as f:
        return [dict(r) for r in csv.DictReader(f)]


def num(text):
    """A CSV field as float; empty or unparsable fields are NaN."""
    if text is None:
        return math.nan
    text = text.strip()
    if not text:
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def finite(x):
    return x is not None and math.isfinite(x)


def fmt_num(x):
    """Short label for κ, N and counts: 3 not 3.0, 1.25 stays 1.25."""
    if not finite(x):
        return "?"
    if float(x).is_integer():
        return str(int(x))
    return f"{x:g}"


def group_key(r):
    return (r.get("variant", ""), num(r.get("kappa")), int(num(r.get("steps")) if finite(num(r.get("steps"))) else 0),
            int(num(r.get("loop"))) if finite(num(r.get("loop"))) else 0)


def count_phrase(counts, unit="runs", per="per group"):
    """'100 runs per group' or '4–100 runs per group' from count columns as given."""
    counts = sorted({int(c) for c in counts if finite(c)})
    if not counts:
        return f"run count not given"
    if len(counts) == 1:
        return f"{counts[0]} {unit if counts[0] != 1 else unit.rstrip('s')} {per}"
    return f"{counts[0]}–{counts[-1]} {unit} {per}"


def loop_names(loops_by_variant):
    """loop index -> name: a variant with loops {0, 1, 2} is the sequential structure."""
    names = {}
    for variant, loops in loops_by_variant.items():
        seq = len(loops) > 1
        for lp in loops:
            names[(variant, lp)] = ({0: "velocity", 1: "outer", 2: "inner"}.get(lp, f"loop {lp}")
                                    if seq else "")
    return names


def steps_colors(all_steps):
    steps = sorted(set(all_steps))
    if len(steps) <= 10:
        return {s: PALETTE[i] for i, s in enumerate(steps)}
    cmap = plt.get_cmap("viridis")
    return {s: cmap(i / (len(steps) - 1)) for i, s in enumerate(steps)}


def pick_steps(steps):
    """At most MAX_STEPS_PER_PANEL values of N to draw in one panel: N = 3, the smallest and the
    largest (a selection of existing columns, not a statistic)."""
    steps = sorted(set(steps))
    if len(steps) <= MAX_STEPS_PER_PANEL:
        return steps
    chosen = []
    for s in ([PREFERRED_STEPS] if PREFERRED_STEPS in steps else []) + [steps[0], steps[-1]]:
        if s not in chosen:
            chosen.append(s)
    for s in steps:  # fill up (only when 3 was absent and there is room)
        if len(chosen) >= MAX_STEPS_PER_PANEL:
            break
        if s not in chosen:
            chosen.append(s)
    return sorted(chosen[:MAX_STEPS_PER_PANEL])


def pick_groups(keys, limit):
    """Groups (variant, kappa, steps, ...) for one-panel-per-group figures: all when they fit,
    otherwise the ones with N = 3 (or the N closest to 3), then the first `limit`."""
    keys = sorted(keys)
    if len(keys) <= limit:
        return keys, ""
    all_steps = sorted({k[2] for k in keys})
    best = min(all_steps, key=lambda s: (abs(s - PREFERRED_STEPS), s))
    chosen = [k for k in keys if k[2] == best]
    note = f" Shown: the {min(len(chosen), limit)} groups with N = {best} of {len(keys)} groups"
    if len(chosen) > limit:
        chosen = chosen[:limit]
    return chosen, note + " (all groups are in the CSV tables)."


def grid(n, max_cols=3):
    cols = min(max_cols, max(1, n))
    rows = (n + cols - 1) // cols
    return rows, cols


def subplots(n, panel_w=3.6, panel_h=2.55, max_cols=3, top_extra=0.45, sharex=False, sharey=False):
    rows, cols = grid(n, max_cols)
    w = panel_w * cols + 0.9
    h = panel_h * rows + 0.75 + top_extra
    fig, axes = plt.subplots(rows, cols, figsize=(w, h), squeeze=False, sharex=sharex, sharey=sharey)
    flat = [ax for row in axes for ax in row]
    for ax in flat[n:]:
        ax.set_visible(False)
    fig.subplots_adjust(left=0.75 / w + 0.02, right=1 - 0.2 / w, bottom=0.55 / h,
                        top=1 - (0.35 + top_extra) / h, wspace=0.32, hspace=0.5)
    return fig, flat[:n]


def choose_yscale(ax, values):
    """Symmetric-log y axis when the plotted values span more than three decades (abscissas
    and margins approach 0 from one side): linear within ±linthresh, logarithmic beyond."""
    mags = [abs(v) for v in values if finite(v) and v != 0.0]
    if not mags:
        return ""
    hi, lo = max(mags), min(mags)
    if hi / lo <= 1e3:
        return ""
    linthresh = 10.0 ** math.floor(math.log10(hi) - 3.0)
    ax.set_yscale("symlog", linthresh=linthresh, linscale=0.5)
    ax.autoscale_view()
    ys = [v for v in values if finite(v)]
    if min(ys) >= 0.0:    # one-signed data: no empty half-axis on the other side of 0
        ax.set_ylim(bottom=-0.3 * linthresh)
    elif max(ys) <= 0.0:
        ax.set_ylim(top=0.3 * linthresh)
    return f"{linthresh:g}"


# ---------------------------------------------------------------------------------------------
# Saving


class Writer:
    def __init__(self, report_dir):
        self.dir = os.path.join(report_dir, "figures")
        os.makedirs(self.dir, exist_ok=True)
        self.entries = []
        self.skipped = []
        self.failed = []

    def save(self, fig, name, title, caption):
        # Distinct, fixed id salt per figure: reruns are byte-identical and the clip-path ids of
        # figures inlined into one HTML page do not collide.
        plt.rcParams["svg.hashsalt"] = "icestab-" + name
        svg = os.path.join(self.dir, name + ".svg")
        pdf = os.path.join(self.dir, name + ".pdf")
        fig.savefig(svg + ".tmp", format="svg", metadata={"Date": None})
        fig.savefig(pdf + ".tmp", format="pdf", metadata={"CreationDate": None, "ModDate": None})
        plt.close(fig)
        os.replace(svg + ".tmp", svg)
        os.replace(pdf + ".tmp", pdf)
        self.entries.append({"name": name, "title": title, "caption": caption})

    def skip(self, name, reason):
        self.skipped.append((name, reason))

    def finish(self):
        produced = {e["name"] for e in self.entries}
        for name in FIGURES:  # remove stale figures of an earlier report
            if name not in produced:
                for ext in (".svg", ".pdf"):
                    p = os.path.join(self.dir, name + ext)
                    if os.path.exists(p):
                        os.remove(p)
        order = {n: i for i, n in enumerate(FIGURES)}
        self.entries.sort(key=lambda e: order.get(e["name"], len(order)))
        path = os.path.join(self.dir, "figures.json")
        with open(path + ".tmp", "w", encoding="utf-8") as f:
            json.dump(self.entries, f, ensure_ascii=False, indent=1)
            f.write("\n")
        os.replace(path + ".tmp", path)


# ---------------------------------------------------------------------------------------------
# Envelopes (envelopes.csv)


def envelope_layout(rows):
    """Groups -> panels: one panel per group (variant, loop, κ, N) drawn. When the (variant, loop,
    κ) combinations fit in one row (≤ 4) the panels form a matrix, columns κ and rows N; with
    many N per κ only N = 3, the smallest and the largest are drawn; beyond MAX_PANELS only N = 3
    (or the N closest to it), then the first MAX_PANELS."""
    groups = {}
    for r in rows:
        groups.setdefault(group_key(r), []).append(r)
    for k in groups:
        groups[k].sort(key=lambda r: num(r["t"]))
    loops_by_variant = {}
    for (v, _, _, lp) in groups:
        loops_by_variant.setdefault(v, set()).add(lp)
    names = loop_names(loops_by_variant)
    variants = sorted(loops_by_variant)
    by_col = {}
    for (v, kappa, steps, lp) in groups:
        by_col.setdefault((v, lp, kappa), set()).add(steps)
    col_keys = sorted(by_col)
    all_steps = sorted({s for (_, _, s, _) in groups})
    shown = {c: pick_steps(by_col[c]) for c in col_keys}
    if sum(len(x) for x in shown.values()) > MAX_PANELS:
        best = min(all_steps, key=lambda s: (abs(s - PREFERRED_STEPS), s))
        shown = {c: [best] if best in by_col[c] else pick_steps(by_col[c])[:1] for c in col_keys}
    notes = []
    panels = [(c, s) for c in col_keys for s in shown[c]]
    if len(panels) > MAX_PANELS:
        notes.append(f"Shown: the first {MAX_PANELS} of {len(panels)} panels.")
        panels = panels[:MAX_PANELS]
    shown_steps = sorted({s for _, s in panels})
    if shown_steps != all_steps:
        notes.append("Shown: N = " + ", ".join(str(s) for s in shown_steps) + " of N = "
                     + ", ".join(str(s) for s in all_steps) + " (all in the CSV tables).")
    ncols = len({c for c, _ in panels})
    if 1 < len(shown_steps) and ncols <= 4:   # matrix: columns κ, rows N
        order = sorted(panels, key=lambda p: (shown_steps.index(p[1]), col_keys.index(p[0])))
        cells = {}
        cols_used = sorted({c for c, _ in panels}, key=col_keys.index)
        for (c, s) in order:
            cells[(shown_steps.index(s), cols_used.index(c))] = (c, s)
        layout = (len(shown_steps), len(cols_used), cells)
    else:
        rows_, cols_ = grid(len(panels))
        layout = (rows_, cols_, {(i // cols_, i % cols_): p for i, p in enumerate(panels)})
    colors = steps_colors(shown_steps)

    def title(p):
        (v, lp, kappa), steps = p
        parts = []
        if len(variants) > 1:
            parts.append(v)
        if names.get((v, lp)):
            parts.append(names[(v, lp)] + " loop")
        parts.append(f"κ = {fmt_num(kappa)}, N = {steps}")
        return ", ".join(parts)

    return groups, layout, colors, title, notes


def layout_axes(layout, sharey=False, panel_w=3.6, panel_h=2.45):
    """(fig, [(ax, panel)]) for a layout of envelope_layout."""
    rows, cols, cells = layout
    w = panel_w * cols + 0.9
    h = panel_h * rows + 1.2
    fig, axes = plt.subplots(rows, cols, figsize=(w, h), squeeze=False, sharex=True,
                             sharey=sharey)
    fig.subplots_adjust(left=0.75 / w + 0.02, right=1 - 0.2 / w, bottom=0.55 / h,
                        top=1 - 0.65 / h, wspace=0.32, hspace=0.55)
    out = []
    for i in range(rows):
        for j in range(cols):
            ax = axes[i][j]
            if (i, j) in cells:
                out.append((ax, cells[(i, j)]))
            else:
                ax.set_visible(False)
    return fig, out


def label_envelope_panel(ax, title, ylabel, xlabel="time t (s)"):
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.tick_params(labelbottom=True, labelleft=True)


def envelope_caption_notes(panels, values, approx, notes, source):
    """One y scale for the shared axes of `panels`, and what the caption says of it, of sketch
    quantiles (`approx`, the `source` CSV) and of the panels left out (`notes`)."""
    symlog = ""
    for ax, _ in panels:
        symlog = choose_yscale(ax, values)
    text = ""
    if symlog:
        text += " Symmetric-log y axis (linear near 0)."
    if approx:
        text += f" Some quantiles are sketch approximations ({source}exact = 0)."
    if notes:
        text += " " + " ".join(notes)
    return text


def envelope_figure(w, rows, name, prefix, title, ylabel, what, zero_line=True,
                    source="envelopes.csv", xlabel="time t (s)", at="at each frozen time",
                    zero_note=""):
    if not rows:
        w.skip(name, f"{source} missing or empty")
        return
    cols = [f"{prefix}_{q}" for q in ("min", "p05", "median", "p95", "max")]
    rows = [r for r in rows if any(finite(num(r.get(c))) for c in cols)]
    if not rows:
        w.skip(name, f"no {prefix} values in {source}")
        return
    groups, layout, colors, ptitle, notes = envelope_layout(rows)
    fig, panels = layout_axes(layout, sharey=True)
    counts, approx, values = [], False, []
    for ax, p in panels:
        (v, lp, kappa), steps = p
        g = groups[(v, kappa, steps, lp)]
        t = [num(r["t"]) for r in g]
        lo, p05, med, p95, hi = ([num(r[c]) for r in g] for c in cols)
        c = colors[steps]
        ax.fill_between(t, lo, hi, color=c, alpha=0.18, linewidth=0)
        ax.fill_between(t, p05, p95, color=c, alpha=0.45, linewidth=0)
        ax.plot(t, med, color=c, linewidth=1.1)
        counts += [num(r.get("n")) for r in g]
        approx = approx or any(num(r.get("exact")) == 0 for r in g)
        values += lo + hi + med
        if zero_line:
            ax.axhline(0.0, color="0.25", linewidth=0.7, linestyle=":")
        label_envelope_panel(ax, ptitle(p), ylabel, xlabel)
    more = envelope_caption_notes(panels, values, approx, notes, source + ", ")
    handles = [Patch(color="0.5", alpha=0.18, label="min–max"),
               Patch(color="0.5", alpha=0.55, label="5–95 %"),
               Line2D([], [], color="0.3", label="median")]
    fig.legend(handles=handles, loc="upper center", ncol=3, frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    caption = (f"{what} across runs {at}: light band min–max, dark band 5th–95th "
               f"percentile, line median; one panel per group (κ, N); {count_phrase(counts)}."
               + zero_note)
    w.save(fig, name, title, caption + more)


def true_envelope_figure(w, env, true_env, name, prefix, title, ylabel, what, extreme):
    """The envelope of `prefix` of the believed loop (envelopes.csv) and of the true loop
    (true_envelopes.csv) in the same panels: per loop the 5–95 % band, the median and the
    `extreme` ("min" or "max", the side that decides the certificate) as a thin line."""
    if true_env is None:
        return  # no true loop apart from the believed one: not this report's figure
    cols = [f"{prefix}_{q}" for q in ("p05", "median", "p95", extreme)]
    loops = [(lbl, color, [r for r in (rows or []) if any(finite(num(r.get(c))) for c in cols)])
             for lbl, color, rows in (("believed", BELIEVED_COLOR, env), ("true", TRUE_COLOR, true_env))]
    if not loops[0][2] or not loops[1][2]:
        w.skip(name, f"no {prefix} values in envelopes.csv or true_envelopes.csv")
        return
    _, layout, _, ptitle, notes = envelope_layout(loops[0][2])
    by_loop = [(lbl, color, envelope_layout(rows)[0]) for lbl, color, rows in loops]
    fig, panels = layout_axes(layout, sharey=True)
    counts, approx, values = [], False, []
    for ax, p in panels:
        (v, lp, kappa), steps = p
        for _, color, groups in by_loop:
            g = groups.get((v, kappa, steps, lp), [])
            t = [num(r["t"]) for r in g]
            p05, med, p95, ext = ([num(r[c]) for r in g] for c in cols)
            ax.fill_between(t, p05, p95, color=color, alpha=0.3, linewidth=0)
            ax.plot(t, med, color=color, linewidth=1.1)
            ax.plot(t, ext, color=color, linewidth=0.6, linestyle="--")
            counts += [num(r.get("n")) for r in g]
            approx = approx or any(num(r.get("exact")) == 0 for r in g)
            values += p05 + p95 + med + ext
        ax.axhline(0.0, color="0.25", linewidth=0.7, linestyle=":")
        label_envelope_panel(ax, ptitle(p), ylabel)
    more = envelope_caption_notes(panels, values, approx, notes, "")
    handles = [Patch(color=BELIEVED_COLOR, alpha=0.5, label="believed (design model) 5–95 %"),
               Patch(color=TRUE_COLOR, alpha=0.5, label="true (plant) 5–95 %"),
               Line2D([], [], color="0.3", label="median"),
               Line2D([], [], color="0.3", linewidth=0.6, linestyle="--", label=extreme)]
    fig.legend(handles=handles, loc="upper center", ncol=4, frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    caption = (f"{what} across runs at each frozen time, of the believed loop (blue: the design "
               "model's, what the controller certifies) and of the true loop (red: the applied "
               "gain on the plant): band 5th–95th percentile, line median, dashed line the "
               f"{'minimum' if extreme == 'min' else 'maximum'}; one panel per group (κ, N); "
               f"{count_phrase(counts, per='per group and loop')}.")
    w.save(fig, name, title, caption + more)


def fraction_stable_figure(w, rows):
    """One panel per (variant, loop, κ), one line per N (every N: lines stay readable)."""
    name = "fraction_stable"
    rows = [r for r in (rows or []) if finite(num(r.get("fraction_stable")))]
    if not rows:
        w.skip(name, "no fraction_stable values in envelopes.csv")
        return
    groups = {}
    for r in rows:
        groups.setdefault(group_key(r), []).append(r)
    loops_by_variant = {}
    for (v, _, _, lp) in groups:
        loops_by_variant.setdefault(v, set()).add(lp)
    names = loop_names(loops_by_variant)
    variants = sorted(loops_by_variant)
    panels = sorted({(v, lp, kappa) for (v, kappa, _, lp) in groups})
    note = ""
    if len(panels) > MAX_PANELS:
        note = f" Shown: the first {MAX_PANELS} of {len(panels)} panels."
        panels = panels[:MAX_PANELS]
    all_steps = sorted({s for (_, _, s, _) in groups})
    colors = steps_colors(all_steps)
    fig, axes = subplots(len(panels), sharex=True, sharey=True, top_extra=0.25 + 0.18 * ((len(all_steps) - 1) // 13))
    counts = []
    for ax, (v, lp, kappa) in zip(axes, panels):
        for steps in all_steps:
            g = sorted(groups.get((v, kappa, steps, lp), []), key=lambda r: num(r["t"]))
            if not g:
                continue
            ax.plot([num(r["t"]) for r in g], [num(r["fraction_stable"]) for r in g],
                    color=colors[steps], drawstyle="steps-post", linewidth=1.1)
            counts += [num(r.get("n")) for r in g]
        ax.set_ylim(-0.03, 1.03)
        parts = [v] if len(variants) > 1 else []
        if names.get((v, lp)):
            parts.append(names[(v, lp)] + " loop")
        parts.append(f"κ = {fmt_num(kappa)}")
        ax.set_title(", ".join(parts))
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("fraction stable (–)")
        ax.tick_params(labelbottom=True, labelleft=True)
    handles = [Line2D([], [], color=colors[s], label=f"N = {s}") for s in all_steps]
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 13), frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    caption = ("Fraction of runs whose closed-loop design is stable (spectral abscissa < 0) at "
               f"each frozen time; one panel per κ, one line per N; {count_phrase(counts)}.")
    w.save(fig, name, "Fraction of stable designs over time", caption + note)


# ---------------------------------------------------------------------------------------------
# Eigenvalue clouds (clouds.csv, hulls.csv)


def cloud_points(clouds):
    """{(group, kind): ([re], [im])} of the finite cloud points."""
    pts = {}
    for r in clouds:
        re_, im_ = num(r.get("re")), num(r.get("im"))
        if finite(re_) and finite(im_):
            x, y = pts.setdefault((group_key(r), r.get("kind", "closed")), ([], []))
            x.append(re_)
            y.append(im_)
    return pts


def hull_polygons(hulls):
    """{(group, kind): [(vertex, re, im)]} of the whole-run hulls (window all)."""
    polys = {}
    for r in hulls:
        if r.get("window", "all") != "all":
            continue
        re_, im_ = num(r.get("re")), num(r.get("im"))
        if finite(re_) and finite(im_):
            polys.setdefault((group_key(r), r.get("kind", "closed")), []).append(
                (num(r.get("vertex")), re_, im_))
    return polys


def group_run_counts(step_rows, env_rows):
    """Runs per (variant, kappa, N): from the step table, else from the envelopes."""
    runs = {}
    for r in step_rows or []:
        runs[(r.get("variant", ""), num(r.get("kappa")), int(num(r.get("steps"))))] = num(r.get("runs"))
    if not runs:
        for r in env_rows or []:
            k = group_key(r)
            runs[k[:3]] = max(runs.get(k[:3], 0), num(r.get("n")))
    return runs


# (kind, colour, zorder, hull line style) of the Fig. 13 clouds: open loop below closed loop.
OPEN_CLOSED_SERIES = (("open", OPEN_COLOR, 1, "--"), ("closed", CLOSED_COLOR, 2, "-"))
# The believed closed loop below the true one.
BELIEVED_TRUE_SERIES = (("believed", BELIEVED_COLOR, 1, "--"), ("true", TRUE_COLOR, 2, "-"))


def draw_cloud_panel(ax, k, pts, polys, zoomed, raster, series=OPEN_CLOSED_SERIES):
    """One panel of a group's points and hulls, one cloud per series (kind, colour, zorder,
    hull line style); returns the points right of -ZOOM_RE (zoom)."""
    zoom_pts = []
    for kind, color, z, ls in series:
        if (k, kind) in pts:
            x, y = pts[(k, kind)]
            ax.plot(x, y, linestyle="none", marker="o", markersize=1.6 if not zoomed else 2.0,
                    markeredgewidth=0, color=color, alpha=0.4, zorder=z)
            if zoomed:
                zoom_pts += [(a, b) for a, b in zip(x, y) if a >= -ZOOM_RE]
        if (k, kind) in polys:
            vs = [(a, b) for (_, a, b) in sorted(polys[(k, kind)])]
            if len(vs) >= 3:
                ax.add_patch(Polygon(vs, closed=True, fill=False, edgecolor=color,
                                     linewidth=1.0, linestyle=ls, zorder=z + 2))
            else:
                ax.plot([a for a, _ in vs], [b for _, b in vs], color=color,
                        linewidth=1.0, linestyle=ls, zorder=z + 2)
            ax.update_datalim(vs)
            if zoomed:
                zoom_pts += [(a, b) for a, b in vs if a >= -ZOOM_RE]
    if raster:  # all points of the panel in one raster (zorder below the hulls)
        ax.set_rasterization_zorder(2.5)
    ax.autoscale_view()
    ax.axvline(0.0, color="0.25", linewidth=0.7, linestyle=":", zorder=5)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (rad/s)")
    return zoom_pts


def set_zoom_limits(zax, zoom_pts):
    """Zoom limits: the points and hull vertices right of -ZOOM_RE (axis limits only)."""
    if not zoom_pts:
        zax.set_visible(False)
        return
    right = max(0.0, max(a for a, _ in zoom_pts))
    top = max(abs(b) for _, b in zoom_pts)
    top = top if top > 0 else 0.1
    zax.set_xlim(-ZOOM_RE - 0.04 * (ZOOM_RE + right), right + 0.04 * (ZOOM_RE + right) + 1e-3)
    zax.set_ylim(-1.08 * top, 1.08 * top)


def cloud_panels(pts, polys, series, step_rows, env_rows):
    """The figure of per-group cloud panels (the whole plane and a zoom on the slow modes,
    Re λ ≥ −ZOOM_RE) of `pts` and `polys` ({(group, kind): ...}) for the kinds of `series`;
    (fig, run counts, rasterized, note), or None when no group has a finite eigenvalue."""
    keys = sorted({k for (k, _) in pts} | {k for (k, _) in polys})
    if not keys:
        return None
    keys, note = pick_groups(keys, MAX_GROUP_PANELS)
    loops_by_variant = {}
    for (v, _, _, lp) in {k for (k, _) in pts} | {k for (k, _) in polys}:
        loops_by_variant.setdefault(v, set()).add(lp)
    lnames = loop_names(loops_by_variant)
    variants = sorted(loops_by_variant)
    runs = group_run_counts(step_rows, env_rows)
    n_points = sum(len(pts[(k, kind)][0]) for k in keys for kind in [s[0] for s in series]
                   if (k, kind) in pts)
    raster = n_points > RASTER_POINTS
    fig, axes = subplots(2 * len(keys), panel_w=3.1, panel_h=2.75, max_cols=4 if len(keys) > 1 else 2)
    counts = []
    for i, k in enumerate(keys):
        v, kappa, steps, lp = k
        draw_cloud_panel(axes[2 * i], k, pts, polys, False, raster, series)
        zax = axes[2 * i + 1]
        set_zoom_limits(zax, draw_cloud_panel(zax, k, pts, polys, True, raster, series))
        counts.append(runs.get((v, kappa, steps), math.nan))
        parts = [v] if len(variants) > 1 else []
        if lnames.get((v, lp)):
            parts.append(lnames[(v, lp)] + " loop")
        parts.append(f"κ = {fmt_num(kappa)}, N = {steps}")
        axes[2 * i].set_title(", ".join(parts))
        zax.set_title(f"zoom Re λ ≥ −{ZOOM_RE:g} 1/s")
    return fig, counts, raster, note


def cloud_legend(fig, series, labels):
    """One legend entry per (kind, label) of `labels`, in that order: the colour of its series,
    a point and its hull line style."""
    style = {kind: (color, ls) for kind, color, _, ls in series}
    handles = [Line2D([], [], color=style[kind][0], marker="o", linestyle=style[kind][1],
                      markersize=3, label=label) for kind, label in labels]
    fig.legend(handles=handles, loc="upper center", ncol=2, frameon=False, bbox_to_anchor=(0.5, 1.0))


def eigen_clouds_figure(w, clouds, hulls, step_rows, env_rows):
    name = "eigen_clouds"
    clouds, hulls = clouds or [], hulls or []
    if not clouds and not hulls:
        w.skip(name, "clouds.csv and hulls.csv missing or empty (eigenvalues not recorded)")
        return
    drawn = cloud_panels(cloud_points(clouds), hull_polygons(hulls), OPEN_CLOSED_SERIES,
                         step_rows, env_rows)
    if drawn is None:
        w.skip(name, "no finite eigenvalues in clouds.csv / hulls.csv")
        return
    fig, counts, raster, note = drawn
    cloud_legend(fig, OPEN_CLOSED_SERIES, [("closed", "closed loop Ā − B̄K̄ (points, hull)"),
                                           ("open", "open loop A (points, hull)")])
    caption = ("Eigenvalues of the closed-loop (blue) and open-loop (orange) frozen-time "
               "matrices over all frozen times of all runs (subsampled points) with the convex "
               "hull of every eigenvalue over the whole run (window all); dotted line Re λ = 0; "
               f"per group the whole plane and a zoom on Re λ ≥ −{ZOOM_RE:g} 1/s; "
               f"{count_phrase(counts)}.")
    if raster:
        caption += " Points are rasterized."
    w.save(fig, name, "Eigenvalue clouds (Fig. 13)", caption + note)


def closed_as(d, kind):
    """The closed-loop entries of a {(group, kind): ...} map, relabelled (group, kind)."""
    return {(k, kind): v for (k, kd), v in d.items() if kd == "closed"}


def eigen_clouds_true_figure(w, clouds, hulls, true_clouds, true_hulls, step_rows, env_rows):
    """Fig. 13 with the true loop: per group the believed closed-loop cloud (the design model's
    Ā − B̄K̄) and the true one (the applied K̄ on the plant), points and whole-run hulls."""
    name = "eigen_clouds_true"
    if true_clouds is None and true_hulls is None:
        return  # no true loop apart from the believed one: not this report's figure
    if not true_clouds and not true_hulls:
        w.skip(name, "true_clouds.csv and true_hulls.csv empty (eigenvalues not recorded)")
        return
    pts = {**closed_as(cloud_points(clouds or []), "believed"),
           **closed_as(cloud_points(true_clouds or []), "true")}
    polys = {**closed_as(hull_polygons(hulls or []), "believed"),
             **closed_as(hull_polygons(true_hulls or []), "true")}
    drawn = cloud_panels(pts, polys, BELIEVED_TRUE_SERIES, step_rows, env_rows)
    if drawn is None:
        w.skip(name, "no finite eigenvalues in true_clouds.csv / true_hulls.csv")
        return
    fig, counts, raster, note = drawn
    cloud_legend(fig, BELIEVED_TRUE_SERIES,
                 [("believed", "believed: design model Ā − B̄K̄ (points, hull)"),
                  ("true", "true: plant with the applied K̄ (points, hull)")])
    caption = ("Closed-loop frozen-time eigenvalues of the believed loop (blue, dashed hull: the "
               "design model's, what the controller certifies) and of the true loop (red, solid "
               "hull: the applied gain on the plant's Jacobians at the same frozen time) over "
               "all frozen times of all runs (subsampled points) with the convex hull of every "
               "eigenvalue over the whole run; dotted line Re λ = 0; per group the whole plane "
               f"and a zoom on Re λ ≥ −{ZOOM_RE:g} 1/s; {count_phrase(counts)}.")
    if raster:
        caption += " Points are rasterized."
    w.save(fig, name, "Eigenvalue clouds, true beside believed", caption + note)


# ---------------------------------------------------------------------------------------------
# Step cost (step_table.csv)


def step_cost_figure(w, rows):
    name = "step_cost"
    rows = rows or []
    lines = {}
    for r in rows:
        s = num(r.get("steps"))
        if finite(s) and s > 0:
            lines.setdefault((r.get("variant", ""), num(r.get("kappa"))), []).append(
                (s, num(r.get("J_over_N3")), num(r.get("paper_J_over_N3")), num(r.get("runs"))))
    all_steps = sorted({p[0] for pts in lines.values() for p in pts})
    if len(all_steps) < 2 or not any(finite(p[1]) for pts in lines.values() for p in pts):
        w.skip(name, "step_table.csv has fewer than two values of N or no J/J(3)")
        return
    keys = sorted(lines)
    variants = sorted({v for v, _ in keys})
    kappas = sorted({k for _, k in keys})
    cmap = plt.get_cmap("viridis")
    kcolor = {k: (PALETTE[i] if len(kappas) <= 10 else cmap(i / max(1, len(kappas) - 1)))
              for i, k in enumerate(kappas)}
    styles = ["-", "--", ":", "-."]
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.12, top=0.95)
    counts, paper_shown = [], False
    paper = {k: [(p[0], p[2]) for p in sorted(lines[k]) if finite(p[2])] for k in keys}
    paper_sets = {tuple(v) for v in paper.values() if v}
    paper_common = len(paper_sets) == 1  # the paper's column does not depend on κ
    for k in keys:
        v, kappa = k
        pts = sorted(lines[k])
        label = f"κ = {fmt_num(kappa)}" + (f", {v}" if len(variants) > 1 else "")
        xs = [p[0] for p in pts if finite(p[1])]
        ys = [p[1] for p in pts if finite(p[1])]
        ax.plot(xs, ys, color=kcolor[kappa], linestyle=styles[variants.index(v) % len(styles)],
                marker="o", markersize=3.5, label=label, zorder=2)
        counts += [p[3] for p in pts]
    for k in keys:
        if paper[k] and (not paper_common or not paper_shown):
            paper_shown = True
            ax.plot([a for a, _ in paper[k]], [b for _, b in paper[k]], linestyle="none",
                    marker="D", markersize=6, markerfacecolor="none", zorder=3,
                    markeredgecolor="0.1" if paper_common else kcolor[k[1]], markeredgewidth=1.1)
    ax.axhline(1.0, color="0.25", linewidth=0.7, linestyle=":")
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(all_steps))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel("relinearization step N (time steps per redesign, log scale)")
    ax.set_ylabel("cost ratio J(N) / J(3) (–)")
    handles, _ = ax.get_legend_handles_labels()
    if paper_shown:
        handles.append(Line2D([], [], linestyle="none", marker="D", markerfacecolor="none",
                              markeredgecolor="0.2", label="paper Table 9"))
    ax.legend(handles=handles, loc="best", frameon=False)
    caption = ("Mean over initial conditions of the paired cost ratio J(N)/J(3) against the "
               "relinearization step N, one line per κ (step_table.csv, J_over_N3)")
    caption += ("; hollow diamonds: the paper's Table 9 J(N)/J(3)" + ("" if paper_common else " per κ")) if paper_shown else ""
    caption += f"; {count_phrase(counts, per='per (κ, N)')}."
    w.save(fig, name, "Cost against relinearization step (Table 9)", caption)


# ---------------------------------------------------------------------------------------------
# Stability map (ic_points.csv, stability_hulls.csv)

IC_DIMS = ["dh_m", "du_mps", "dalpha_or_dw", "dq_rad_s", "dtheta_rad"]


def ic_axis(dim, perturbs_w):
    """(label, scale) of an IC column; angles are shown in degrees."""
    deg = 180.0 / math.pi
    if dim == "dh_m":
        return "Δh (m)", 1.0
    if dim == "du_mps":
        return "Δu (m/s)", 1.0
    if dim == "dalpha_or_dw":
        if perturbs_w is None:
            return "Δα (rad) or Δw (m/s)", 1.0
        return ("Δw (m/s)", 1.0) if perturbs_w else ("Δα (deg)", deg)
    if dim == "dq_rad_s":
        return "Δq (deg/s)", deg
    if dim == "dtheta_rad":
        return "Δθ (deg)", deg
    return dim, 1.0


def campaign_perturbs_w(results_dir):
    """True when the campaign perturbs w instead of α (the manifest's
    initial_conditions.third_dimension is "w_mps"), None when unknown (no results directory, or
    a manifest without it)."""
    if not results_dir:
        return None
    path = os.path.join(results_dir, "manifest.json")
    try:
        with open(path, encoding="utf-8") as f:
            ics = json.load(f).get("initial_conditions")
    except (OSError, ValueError) as e:
        print(f"report_figures: {path}: {e}", file=sys.stderr)
        return None
    third = ics.get("third_dimension") if isinstance(ics, dict) else None
    if third not in ("w_mps", "alpha_rad"):
        return None
    return third == "w_mps"


def stability_map_figure(w, points, hulls, results_dir):
    name = "stability_map"
    points, hulls = points or [], hulls or []
    if not points:
        w.skip(name, "ic_points.csv missing or empty")
        return
    spread = []
    for d in IC_DIMS:
        vals = [num(r.get(d)) for r in points if finite(num(r.get(d)))]
        if vals and min(vals) != max(vals):
            spread.append(d)
    if len(spread) < 2:
        w.skip(name, "fewer than two initial-condition dimensions vary")
        return
    xd, yd = spread[0], spread[1]
    perturbs_w = campaign_perturbs_w(results_dir)
    xlabel, xs = ic_axis(xd, perturbs_w)
    ylabel, ys = ic_axis(yd, perturbs_w)
    gpts = {}
    for r in points:
        k = (r.get("variant", ""), num(r.get("kappa")), int(num(r.get("steps"))))
        gpts.setdefault(k, []).append((num(r.get(xd)) * xs, num(r.get(yd)) * ys,
                                       num(r.get("stable")) == 1))
    ghull = {}
    for r in hulls:
        k = (r.get("variant", ""), num(r.get("kappa")), int(num(r.get("steps"))))
        xn, yn = r.get("x_name"), r.get("y_name")
        if (xn, yn) == (xd, yd):
            ghull.setdefault(k, []).append((num(r.get("vertex")), num(r.get("x")) * xs,
                                            num(r.get("y")) * ys))
        elif (xn, yn) == (yd, xd):
            ghull.setdefault(k, []).append((num(r.get("vertex")), num(r.get("y")) * xs,
                                            num(r.get("x")) * ys))
    keys, note = pick_groups(list(gpts), MAX_GROUP_PANELS)
    variants = sorted({k[0] for k in keys})
    fig, axes = subplots(len(keys), panel_w=3.5, panel_h=2.9, sharex=True, sharey=True)
    counts = []
    for ax, k in zip(axes, keys):
        v, kappa, steps = k
        pts = gpts[k]
        st = [(a, b) for a, b, s in pts if s]
        un = [(a, b) for a, b, s in pts if not s]
        if k in ghull:
            vs = [(a, b) for (_, a, b) in sorted(ghull[k]) if finite(a) and finite(b)]
            if len(vs) >= 3:
                ax.add_patch(Polygon(vs, closed=True, facecolor=matplotlib.colors.to_rgba(STABLE_COLOR, 0.12),
                                     edgecolor=STABLE_COLOR, linewidth=1.0, zorder=1))
            elif vs:
                ax.plot([a for a, _ in vs], [b for _, b in vs], color=STABLE_COLOR, zorder=1)
        if st:
            ax.scatter([a for a, _ in st], [b for _, b in st], s=9, marker="o",
                       color=STABLE_COLOR, linewidths=0, zorder=2)
        if un:
            ax.scatter([a for a, _ in un], [b for _, b in un], s=16, marker="x",
                       color=UNSTABLE_COLOR, linewidths=1.0, zorder=3)
        counts.append(len(pts))
        ax.set_title((f"{v}, " if len(variants) > 1 else "") + f"κ = {fmt_num(kappa)}, N = {steps}"
                     + f" ({len(st)}/{len(pts)} stable)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.tick_params(labelbottom=True, labelleft=True)
    handles = [Line2D([], [], linestyle="none", marker="o", color=STABLE_COLOR, label="stable run"),
               Line2D([], [], linestyle="none", marker="x", color=UNSTABLE_COLOR, label="unstable run"),
               Patch(facecolor=STABLE_COLOR, alpha=0.25, edgecolor=STABLE_COLOR,
                     label="hull of the stable initial conditions")]
    fig.legend(handles=handles, loc="upper center", ncol=3, frameon=False, bbox_to_anchor=(0.5, 1.0))
    caption = (f"Initial conditions in the ({xlabel.split(' (')[0]}, {ylabel.split(' (')[0]}) "
               "plane (the first two perturbed dimensions), coloured by whether the run stayed "
               "stable, with the convex hull of the stable ones; one panel per (κ, N); "
               f"{count_phrase(counts, per='per panel')}.")
    w.save(fig, name, "Stability map of the initial conditions", caption + note)


# ---------------------------------------------------------------------------------------------
# Time series (RESULTS_DIR/timeseries/run_*.csv)

TS_PANELS = [  # column, label, scale
    ("h", "altitude h (m)", 1.0),
    ("u", "body velocity u (m/s)", 1.0),
    ("alpha", "angle of attack α (deg)", 180.0 / math.pi),
    ("theta", "pitch angle θ (deg)", 180.0 / math.pi),
    ("q", "pitch rate q (deg/s)", 180.0 / math.pi),
    ("delta_e", "elevator δe (deg)", 180.0 / math.pi),
    ("delta_t", "throttle δt (fraction, –)", 1.0),
]


def timeseries_figure(w, results_dir):
    name = "timeseries"
    if not results_dir:
        w.skip(name, "no RESULTS_DIR given")
        return
    files = sorted(glob.glob(os.path.join(results_dir, "timeseries", "run_*.csv")))
    if not files:
        w.skip(name, "no recorded time series")
        return
    files = files[:MAX_TIMESERIES]
    info = {}
    for r in read_csv(os.path.join(results_dir, "runs.csv")) or []:
        info[r.get("run_id", "").strip()] = r
    series = []
    for path in files:
        rows = read_csv(path) or []
        if not rows:
            continue
        m = re.search(r"run_0*(\d+)\.csv$", os.path.basename(path))
        rid = m.group(1) if m else os.path.basename(path)
        cols = {c: [num(r.get(c)) for r in rows] for c in ["t"] + [p[0] for p in TS_PANELS]}
        series.append((rid, cols, info.get(rid)))
    if not series:
        w.skip(name, "recorded time series are empty")
        return
    groups = sorted({(i.get("variant", ""), i.get("kappa", ""), i.get("steps", "")) for _, _, i in series if i})
    same_group = len(groups) == 1 and all(i for _, _, i in series)
    fig, axes = plt.subplots(4, 2, figsize=(9.0, 9.6), sharex=True)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.06, top=0.97, wspace=0.25, hspace=0.28)
    flat = [a for row in axes for a in row]
    colors = PALETTE if len(series) <= 10 else plt.get_cmap("viridis").colors
    handles = []
    for i, (rid, cols, inf) in enumerate(series):
        c = colors[i % len(colors)]
        label = f"run {rid}"
        if inf and not same_group:
            label += f" (κ = {inf.get('kappa', '?')}, N = {inf.get('steps', '?')})"
        if inf and inf.get("status", "ok") not in ("ok", ""):
            label += f", {inf.get('status')}"
        for ax, (col, _, scale) in zip(flat, TS_PANELS):
            y = cols.get(col)
            if y and any(finite(v) for v in y):
                ax.plot(cols["t"], [v * scale for v in y], color=c, linewidth=0.9)
        handles.append(Line2D([], [], color=c, label=label))
    for ax, (_, label, _) in zip(flat, TS_PANELS):
        ax.set_ylabel(label)
        ax.tick_params(labelbottom=True)
    for ax in flat[5:7]:
        ax.set_xlabel("time t (s)")
    flat[7].axis("off")
    flat[7].legend(handles=handles, loc="center", frameon=False, ncol=1 if len(handles) <= 6 else 2)
    what = f"{len(series)} recorded run" + ("s" if len(series) != 1 else "")
    if same_group:
        v, k, s = groups[0]
        what += f" (variant {v}, κ = {k}, N = {s})"
    caption = (f"Closed-loop time histories of altitude, body velocity u, angle of attack, pitch "
               f"angle, pitch rate, elevator and throttle for {what}; "
               f"the first {MAX_TIMESERIES} recorded runs at most.")
    w.save(fig, name, "Time histories (Figs. 11–12)", caption)


# ---------------------------------------------------------------------------------------------
# Controller comparison (comparison_timeseries.csv, comparison_pairs.csv)

def controller_overlay_figure(w, index, results_dir):
    """Figs. 11-12 style: the paired runs of the first recorded initial condition, one column
    of panels per κ (at most three), one line per controller variant."""
    name = "controller_overlay"
    if not index:
        w.skip(name, "no paired time series (comparison_timeseries.csv)")
        return
    if not results_dir:
        w.skip(name, "no RESULTS_DIR given")
        return
    first_ic = min(int(r["ic_index"]) for r in index)
    rows = [r for r in index if int(r["ic_index"]) == first_ic]
    kappas = sorted({r["kappa"] for r in rows}, key=float)[:3]
    variants = []
    for r in rows:
        if r["variant"] not in variants:
            variants.append(r["variant"])
    panels = TS_PANELS
    fig, axes = plt.subplots(len(panels), len(kappas), figsize=(3.3 * len(kappas) + 0.8, 12.0),
                             sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.05, top=0.95, wspace=0.3, hspace=0.25)
    for j, k in enumerate(kappas):
        for r in rows:
            if r["kappa"] != k:
                continue
            path = os.path.join(results_dir, "timeseries", "run_%08d.csv" % int(r["run_id"]))
            data = read_csv(path) or []
            if not data:
                continue
            t = [num(d.get("t")) for d in data]
            c = PALETTE[variants.index(r["variant"]) % len(PALETTE)]
            for i, (col, _, scale) in enumerate(panels):
                axes[i][j].plot(t, [num(d.get(col)) * scale for d in data], color=c, linewidth=0.9)
        axes[0][j].set_title(f"κ = {k}")
        axes[-1][j].set_xlabel("time t (s)")
    for i, (_, label, _) in enumerate(panels):
        axes[i][0].set_ylabel(label)
    handles = [Line2D([], [], color=PALETTE[i % len(PALETTE)], label=v) for i, v in enumerate(variants)]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), frameon=False)
    caption = (f"The paired runs of initial condition {first_ic}: altitude, body velocity u, angle of "
               "attack, pitch angle, pitch rate, elevator and throttle of each controller variant "
               "(colours), one column per κ.")
    w.save(fig, name, "Controller comparison: time histories (Figs. 11–12 style)", caption)


COMPARED = [  # metric name in comparison_pairs.csv, label
    ("J", "J"),
    ("iae_h", "∫|h − h_ref| (m·s)"),
    ("iae_u", "∫|u − u_ref| (m)"),
    ("effort_e", "∫δė² dt (rad²/s)"),
    ("effort_t", "∫δṫ² dt (1/s)"),
    ("q_sign_changes", "sign changes of q"),
    ("tv_delta_e", "TV(δe) (rad)"),
    ("tv_delta_t", "TV(δt)"),
    ("max_alpha_dev", "max |α − α_trim| (deg)"),
]


def controller_metrics_figure(w, pairs):
    """Paired differences (variant − reference): median and 5th–95th percentile bars, per κ."""
    name = "controller_metrics"
    if not pairs:
        w.skip(name, "no controller comparison (comparison_pairs.csv)")
        return
    combos = []
    for r in pairs:
        key = (r["variant"], r["reference"])
        if key not in combos:
            combos.append(key)
    combos = combos[:4]
    kappas = []
    for r in pairs:
        if r["kappa"] not in kappas:
            kappas.append(r["kappa"])
    fig, axes = subplots(len(COMPARED), panel_w=3.0, panel_h=2.2)
    for ax, (metric, label) in zip(axes, COMPARED):
        x = 0
        ticks, tick_labels = [], []
        for ci, (v, ref) in enumerate(combos):
            for k in kappas:
                row = next((r for r in pairs if r["variant"] == v and r["reference"] == ref
                            and r["kappa"] == k and r["metric"] == metric), None)
                if row is None:
                    continue
                med, lo, hi = num(row["diff_median"]), num(row["diff_p05"]), num(row["diff_p95"])
                if finite(med) and finite(lo) and finite(hi):
                    ax.errorbar([x], [med], yerr=[[med - lo], [hi - med]], fmt="o", ms=3.5,
                                color=PALETTE[ci % len(PALETTE)], capsize=2, linewidth=1.0)
                ticks.append(x)
                tick_labels.append(f"κ {k}")
                x += 1
        ax.axhline(0.0, color="0.3", linewidth=0.7)
        values = [num(r[c]) for r in pairs if r["metric"] == metric
                  for c in ("diff_p05", "diff_median", "diff_p95")]
        choose_yscale(ax, values)
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.set_xticklabels(tick_labels, rotation=0)
        ax.set_title(label)
    for ax in axes[len(COMPARED):]:
        ax.axis("off")
    handles = [Line2D([], [], color=PALETTE[i % len(PALETTE)], marker="o", linestyle="",
                      label=f"{v} − {ref}") for i, (v, ref) in enumerate(combos)]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), frameon=False)
    caption = ("Paired differences (variant − reference) over the initial conditions where both runs "
               "are ok: median (dot) and 5th–95th percentile (bar), per κ; below zero the variant is "
               "lower than the reference.")
    w.save(fig, name, "Controller comparison: paired differences", caption)


def an_ndi_adaptation_figure(w, results_dir):
    """Paper Figs. 10 and B2: the RBF estimate d̂ against the true icing disturbance per channel,
    and the weight history, of the first AN-NDI run whose diagnostics were recorded."""
    name = "an_ndi_adaptation"
    if not results_dir:
        w.skip(name, "no RESULTS_DIR given")
        return
    files = sorted(glob.glob(os.path.join(results_dir, "diagnostics", "run_*.csv")))
    if not files:
        w.skip(name, "no recorded AN-NDI diagnostics")
        return
    rows = read_csv(files[0]) or []
    if not rows:
        w.skip(name, "empty AN-NDI diagnostics")
        return
    m = re.search(r"run_0*(\d+)\.csv$", os.path.basename(files[0]))
    rid = m.group(1) if m else "?"
    t = [num(r.get("t")) for r in rows]
    units = {"u": "m/s²", "w": "m/s²", "q": "rad/s²"}
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 5.6), sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.9, wspace=0.35, hspace=0.3)
    for j, ch in enumerate(["u", "w", "q"]):
        ax = axes[0][j]
        ax.plot(t, [num(r.get("d_true_" + ch)) for r in rows], color="0.2", linewidth=1.4,
                label="true d (iced − clean model)")
        ax.plot(t, [num(r.get("d_hat_" + ch)) for r in rows], color=PALETTE[1], linewidth=0.9,
                label="RBF estimate d̂")
        ax.set_title(f"{ch}̇ channel ({units[ch]})")
        ax = axes[1][j]
        for k in range(1, 5):
            ax.plot(t, [num(r.get(f"W_{ch}_{k}")) for r in rows], color=PALETTE[(k + 1) % len(PALETTE)],
                    linewidth=0.9, label=f"Ŵ {k}")
        ax.set_xlabel("time t (s)")
        ax.set_title(f"weights of the {ch}̇ output")
    axes[0][0].legend(loc="best", frameon=False)
    axes[1][0].legend(loc="best", frameon=False, ncol=2)
    caption = (f"AN-NDI run {rid} (the first with recorded diagnostics): the network's estimate "
               "of the icing term of each channel against the true one (paper Fig. 10's claim) "
               "and the four weights of each output over time (Fig. B2).")
    w.save(fig, name, "AN-NDI adaptation (Figs. 10, B2)", caption)


# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# Robustness margins (margin_envelopes.csv, worst_designs.csv, worst_design_response.csv)


def margin_envelope_rows(rows):
    """margin_envelopes.csv as envelope_figure reads it: `n` is the designs at that time, and a
    +∞ margin (no gain crossover) is left out of the bands (it cannot be drawn)."""
    if rows is None:
        return None
    out = []
    for r in rows:
        d = {k: (v if finite(num(v)) or k in ("variant",) else "") for k, v in r.items()}
        d["n"] = r.get("designs", "")
        out.append(d)
    return out


# The time-varying closed loop (ltv_window_envelope.csv)


def ltv_window_rows(rows):
    """ltv_window_envelope.csv as envelope_figure reads it: `t` the window start, `n` the runs
    with a window there."""
    if rows is None:
        return None
    out = []
    for r in rows:
        d = dict(r)
        d["t"] = r.get("t_s", "")
        d["n"] = r.get("runs", "")
        out.append(d)
    return out


def worst_design_nyquist_figure(w, designs, response):
    """Per group's worst design (drawn ones), the Nyquist plot of L_e(jω) and L_t(jω), each
    channel's balanced disk-margin exclusion disk, and −1."""
    if designs is None:
        return  # no margins in this store: not this report's figure
    drawn = [d for d in designs if d.get("drawn") == "1"]
    if not drawn or not response:
        w.skip("worst_design_nyquist", "no worst design drawn (worst_designs.csv: reason)")
        return
    drawn = drawn[:MAX_PANELS]
    curves = {}
    for r in response:
        k = (r["variant"], num(r["kappa"]), int(num(r["steps"])), r["channel"])
        curves.setdefault(k, []).append((num(r["re"]), num(r["im"])))
    ncol = 3 if len(drawn) > 1 else 1
    fig, axes = subplots(len(drawn), panel_w=3.4, panel_h=3.2, top_extra=0.45 if ncol == 3 else 0.95)
    colors = {"e": "#1f77b4", "t": "#ff7f0e"}
    variants = {d["variant"] for d in drawn}
    for ax, d in zip(axes, drawn):
        key = (d["variant"], num(d["kappa"]), int(num(d["steps"])))
        for ch in ("e", "t"):
            pts = curves.get(key + (ch,), [])
            ax.plot([p[0] for p in pts], [p[1] for p in pts], color=colors[ch], linewidth=1.0)
            c, rad = num(d.get("disk_center_" + ch)), num(d.get("disk_radius_" + ch))
            if finite(c) and finite(rad):
                ax.add_patch(plt.Circle((c, 0.0), rad, color=colors[ch], alpha=0.15, linewidth=0))
        ax.plot([-1.0], [0.0], marker="+", color="k", markersize=8)
        ax.set_xlim(-3.0, 1.0)
        ax.set_ylim(-2.0, 2.0)
        ax.set_aspect("equal")
        ax.axhline(0.0, color="0.6", linewidth=0.5)
        ax.axvline(0.0, color="0.6", linewidth=0.5)
        parts = [d["variant"]] if len(variants) > 1 else []
        parts.append(f"κ = {fmt_num(num(d['kappa']))}, N = {d['steps']}")
        ax.set_title(", ".join(parts) + f"\nrun {d['run_id']} @ t = {num(d['t_s']):.4g} s")
        ax.set_xlabel("Re L(jω)")
        ax.set_ylabel("Im L(jω)")
    handles = [Line2D([], [], color=colors["e"], label="L_e (δe; δt closed)"),
               Line2D([], [], color=colors["t"], label="L_t (δt; δe closed)"),
               Patch(color="0.5", alpha=0.3, label="disk-margin exclusion disk")]
    fig.legend(handles=handles, loc="upper center", ncol=ncol, frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    caption = ("Nyquist plot of the worst design of each group (least phase margin over both "
               "channels, re-flown from the store; worst_design_response.csv): each channel's "
               "loop broken at its plant input with the other loop closed, and the exclusion "
               "disk of its balanced disk margin α (worst_designs.csv), which the curve touches "
               "at the disk-margin peak; + is the critical point −1. Zoomed to "
               "[−3, 1] × [−2, 2].")
    w.save(fig, "worst_design_nyquist", "Worst design per group: Nyquist plot and disk margins",
           caption)


def main(argv):
    if len(argv) > 1 and argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if len(argv) not in (2, 3):
        print("usage: report_figures.py REPORT_DIR [RESULTS_DIR]", file=sys.stderr)
        return 2
    report_dir = argv[1]
    results_dir = argv[2] if len(argv) == 3 else None
    if not os.path.isdir(report_dir):
        print(f"report_figures: {report_dir}: not a directory", file=sys.stderr)
        return 2
    if results_dir is not None and not os.path.isdir(results_dir):
        print(f"report_figures: {results_dir}: not a directory (time series skipped)", file=sys.stderr)
        results_dir = None
    start = time.monotonic()
    rd = lambda f: read_csv(os.path.join(report_dir, f))  # noqa: E731
    env = rd("envelopes.csv")
    steps = rd("step_table.csv")
    true_env = rd("true_envelopes.csv")
    menv = margin_envelope_rows(rd("margin_envelopes.csv"))
    lenv = ltv_window_rows(rd("ltv_window_envelope.csv"))
    w = Writer(report_dir)
    jobs = [
        ("envelope_abscissa", lambda: envelope_figure(
            w, env, "envelope_abscissa", "cl_abscissa", "Closed-loop spectral abscissa envelope",
            "max Re λ(Ā − B̄K̄) (1/s)", "Closed-loop spectral abscissa max Re λ(Ā − B̄K̄)")),
        ("envelope_lambda", lambda: envelope_figure(
            w, env, "envelope_lambda", "lambda", "Adaptive shift Λ envelope", "Λ (1/s)",
            "Adaptive eigenvalue shift Λ(t)", zero_line=False)),
        ("envelope_margin", lambda: envelope_figure(
            w, env, "envelope_margin", "margin", "Certificate margin envelope",
            "margin −Λ − abscissa (1/s)", "Stability-certificate margin −Λ − max Re λ")),
        ("fraction_stable", lambda: fraction_stable_figure(w, env)),
        ("eigen_clouds", lambda: eigen_clouds_figure(w, rd("clouds.csv"), rd("hulls.csv"), steps, env)),
        ("envelope_true_abscissa", lambda: true_envelope_figure(
            w, env, true_env, "envelope_true_abscissa", "cl_abscissa",
            "Closed-loop spectral abscissa, true beside believed", "max Re λ (1/s)",
            "Closed-loop spectral abscissa", "max")),
        ("envelope_true_margin", lambda: true_envelope_figure(
            w, env, true_env, "envelope_true_margin", "margin",
            "Certificate margin, true beside believed", "margin −Λ − abscissa (1/s)",
            "Stability-certificate margin −Λ − max Re λ", "min")),
        ("eigen_clouds_true", lambda: eigen_clouds_true_figure(
            w, rd("clouds.csv"), rd("hulls.csv"), rd("true_clouds.csv"), rd("true_hulls.csv"),
            steps, env)),
        ("margin_envelope_pm_e", lambda: menv is None or envelope_figure(
            w, menv, "margin_envelope_pm_e", "pm_deg_e", "Phase margin envelope, elevator",
            "PM δe (deg)", "Phase margin of the δe loop (δt closed)", zero_line=False)),
        ("margin_envelope_pm_t", lambda: menv is None or envelope_figure(
            w, menv, "margin_envelope_pm_t", "pm_deg_t", "Phase margin envelope, throttle",
            "PM δt (deg)", "Phase margin of the δt loop (δe closed)", zero_line=False)),
        ("margin_envelope_delay_e", lambda: menv is None or envelope_figure(
            w, menv, "margin_envelope_delay_e", "delay_margin_s_e",
            "Delay margin envelope, elevator", "delay margin δe (s)",
            "Delay margin of the δe loop (δt closed)", zero_line=False)),
        ("margin_envelope_delay_t", lambda: menv is None or envelope_figure(
            w, menv, "margin_envelope_delay_t", "delay_margin_s_t",
            "Delay margin envelope, throttle", "delay margin δt (s)",
            "Delay margin of the δt loop (δe closed)", zero_line=False)),
        ("margin_envelope_disk_alpha", lambda: menv is None or envelope_figure(
            w, menv, "margin_envelope_disk_alpha", "disk_alpha", "Disk margin envelope",
            "disk α", "Simultaneous balanced disk margin α", zero_line=False)),
        ("worst_design_nyquist", lambda: worst_design_nyquist_figure(
            w, rd("worst_designs.csv"), rd("worst_design_response.csv"))),
        ("ltv_window_envelope", lambda: lenv is None or envelope_figure(
            w, lenv, "ltv_window_envelope", "log_growth",
            "Window growth of the time-varying closed loop",
            "ln σmax(Φ(t + W, t))",
            "The growth ln σmax(Φ(t + W, t)) of the variational closed loop over each window "
            "[t, t + W]", source="ltv_window_envelope.csv", xlabel="window start t (s)",
            at="at each window start",
            zero_note=(" Dotted: the 0 line, between growth (above: some perturbation present "
                       "at t is larger at t + W) and decay (below: every perturbation has shrunk "
                       "by t + W)."))),
        ("step_cost", lambda: step_cost_figure(w, steps)),
        ("stability_map", lambda: stability_map_figure(
            w, rd("ic_points.csv"), rd("stability_hulls.csv"), results_dir)),
        ("timeseries", lambda: timeseries_figure(w, results_dir)),
        ("controller_overlay", lambda: controller_overlay_figure(
            w, rd("comparison_timeseries.csv"), results_dir)),
        ("controller_metrics", lambda: controller_metrics_figure(w, rd("comparison_pairs.csv"))),
        ("an_ndi_adaptation", lambda: an_ndi_adaptation_figure(w, results_dir)),
    ]
    timing = os.environ.get("ICESTAB_FIGURES_TIMING") == "1"
    for fname, job in jobs:
        t0 = time.process_time()
        try:
            job()
            if timing:
                print(f"report_figures: {fname} {time.process_time() - t0:.2f} s CPU", file=sys.stderr)
        except Exception:  # one bad table must not lose the other figures
            plt.close("all")
            w.failed.append(fname)
            print(f"report_figures: {fname} failed:\n{traceback.format_exc()}", file=sys.stderr)
    w.finish()
    for fname, reason in w.skipped:
        print(f"report_figures: skipped {fname}: {reason}", file=sys.stderr)
    print(f"report_figures: {len(w.entries)} figures in {w.dir} ({time.monotonic() - start:.1f} s)"
          + (f"; failed: {', '.join(w.failed)}" if w.failed else ""))
    return 1 if w.failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
