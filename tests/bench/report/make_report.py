#!/usr/bin/python3
"""bench_frontier's results.json -> REPORT.md (tables, headline figures, max_error check) and
frontier.png (milliseconds per frame against relative RMSE, one panel per scene).

  /usr/bin/python3 make_report.py --results DIR/results.json --markdown REPORT.md \
      --plot frontier.png [--command "tests/bench/report/run.sh"]

The Pareto frontier of a scene is the set of points no other point beats on both median time
and relative RMSE (min time for a given error). Needs python3-matplotlib (deploy/setup.sh).
"""
import argparse
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
import matplotlib.ticker  # noqa: E402

AIM_SPEEDUP = 3.0  # issue 4: the frontier should beat the plain configuration by 3x or more
TIME_SLACK = 1.5  # a max_error point may take up to 1.5x the best point that meets its target

KIND_STYLE = {  # marker, colour, legend label
    "grid": ("o", "#4c72b0", "slices x light grid"),
    "precision": ("s", "#55a868", "float16 buffers"),
    "preintegration": ("D", "#8172b2", "pre-integration on/off"),
    "skipping": ("P", "#937860", "space skipping on/off"),
    "light_events": ("v", "#8c8c8c", "light events off"),
    "thin_light": ("<", "#64b5cd", "thin light on"),
    "phase_table": ("^", "#dd8452", "phase table"),
    "baseline": ("X", "#c44e52", "one slice per voxel"),
    "max_error": ("*", "#000000", "quality.max_error"),
}


def pareto(points):
    """The points on the frontier, fastest first: each has a lower error than every faster one."""
    frontier, best = [], math.inf
    for p in sorted(points, key=lambda p: (p["median_ms"], p["rel_rmse"])):
        if p["rel_rmse"] < best:
            frontier.append(p)
            best = p["rel_rmse"]
    return frontier


def fastest_within(points, error):
    meeting = [p for p in points if p["rel_rmse"] <= error]
    return min(meeting, key=lambda p: p["median_ms"]) if meeting else None


def fmt_ms(ms):
    return f"{ms:.0f}" if ms >= 100 else f"{ms:.1f}"


def fmt_err(e):
    return "inf" if e is None or not math.isfinite(e) else f"{e:.4f}" if e >= 1e-3 else f"{e:.2e}"


def fmt_pred(e):
    """A predicted error; None where the frame said it was not estimated."""
    return "not estimated" if e is None else fmt_err(e)


def fmt_psnr(p):
    return "inf" if p is None else f"{p:.1f}"


def scene_table(scene, points, frontier_ids):
    baseline = next((p for p in points if p["kind"] == "baseline"), None)
    lines = [
        "| | config | slices | light | prec | phase | pre-int | skip | events | median ms | min ms "
        "| light ms | eye ms | rel RMSE | max abs | PSNR dB | speed vs plain |",
        "|---|---|---:|---:|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for p in sorted(points, key=lambda p: p["median_ms"]):
        mark = "**F**" if id(p) in frontier_ids else ""
        speed = f"{baseline['median_ms'] / p['median_ms']:.2f}x" if baseline else ""
        label = p["label"] + (" (target)" if p["kind"] == "max_error" else "")
        lines.append(
            f"| {mark} | {label} | {p['slices']} | {p['light_resolution']} | "
            f"{'f16' if p['precision'] == 'float16' else 'f32'} | {p['phase_path']} | "
            f"{'on' if p['preintegrated'] else 'off'} | {'on' if p['space_skipping'] else 'off'} | "
            f"{'thin' if p.get('thin_light') else 'on' if p.get('light_events', True) else 'off'} | {fmt_ms(p['median_ms'])} | {fmt_ms(p['min_ms'])} | {fmt_ms(p['light_ms'])} | "
            f"{fmt_ms(p['eye_ms'])} | {fmt_err(p['rel_rmse'])} | {fmt_err(p['max_abs'])} | "
            f"{fmt_psnr(p['psnr'])} | {speed} |"
        )
    return lines


def effective_config(p):
    """What a point ran, whatever was asked: rows with the same key are one configuration."""
    return (p["slices"], p["light_resolution"], p["precision"], p["phase_path"],
            p["preintegrated"], p["space_skipping"], p.get("light_events", True),
            p.get("thin_light", False),
            p["table_resolution"] if p["phase_path"] == "per_sample_table" else 0)


def pooled_explicit(points):
    """The explicit points, each one configuration once: where several rows ran the same
    configuration (e.g. `slices 0.25x light 0.5x` and its `preint off` twin when the automatic
    choice is off) its time is the median of their medians, so the luckiest of several noisy
    repeats does not set the bar the max_error choice is held to."""
    groups = {}
    for p in points:
        if p["kind"] != "max_error":
            groups.setdefault(effective_config(p), []).append(p)
    pooled = []
    for group in groups.values():
        times = sorted(q["median_ms"] for q in group)
        mid = len(times) // 2
        median = times[mid] if len(times) % 2 else 0.5 * (times[mid - 1] + times[mid])
        first = dict(group[0])
        first["median_ms"] = median
        first["repeats"] = len(group)
        pooled.append(first)
    return pooled


def pooled_label(p):
    return p["label"] + (f" x{p['repeats']}" if p["repeats"] > 1 else "")


def max_error_checks(scenes, by_scene):
    rows = []
    for s in scenes:
        points = by_scene[s["name"]]
        explicit = pooled_explicit(points)
        for p in sorted((p for p in points if p["kind"] == "max_error"), key=lambda p: -p["target"]):
            target = p["target"]
            best = fastest_within(explicit, target)
            error_ok = p["rel_rmse"] <= target
            ratio = p["median_ms"] / best["median_ms"] if best else None
            time_ok = ratio is not None and ratio <= TIME_SLACK
            rows.append((s["name"], target, p, best, ratio, error_ok, time_ok))
    return rows


def headline(scenes, by_scene, results):
    lines = []
    demo = by_scene.get("demo_cloud")
    if demo:
        # Repeats of one configuration at the median of their times (pooled_explicit).
        best = fastest_within(
            pooled_explicit(demo) + [p for p in demo if p["kind"] == "max_error"], 0.01)
        base = next(p for p in demo if p["kind"] == "baseline")
        if best:
            lines.append(
                f"- **Demo cloud at <= 1% relative RMSE:** {fmt_ms(best['median_ms'])} ms per frame "
                f"({pooled_label(best) if 'repeats' in best else best['label']}, {best['slices']} slices, "
                f"light {best['light_resolution']}, "
                f"rel RMSE {fmt_err(best['rel_rmse'])}), {base['median_ms'] / best['median_ms']:.2f}x "
                f"faster than one slice per voxel ({fmt_ms(base['median_ms'])} ms, rel RMSE "
                f"{fmt_err(base['rel_rmse'])})."
            )
        else:
            lines.append("- **Demo cloud at <= 1% relative RMSE:** no measured point reaches 1%.")
        target = next((p for p in demo if p["kind"] == "max_error" and p["target"] == 0.01), None)
        if target:
            lines.append(
                f"  With `quality.max_error = 0.01` the renderer chose {target['slices']} slices, "
                f"light {target['light_resolution']}: {fmt_ms(target['median_ms'])} ms at rel RMSE "
                f"{fmt_err(target['rel_rmse'])} (predicted {fmt_pred(target['predicted_error'])})."
            )
    lines.append(
        f"- **Frontier against the plain configuration at the same error** (aim: {AIM_SPEEDUP:.0f}x "
        "or more): the fastest point whose rel RMSE is at or under the baseline's."
    )
    for s in scenes:
        points = by_scene[s["name"]]
        base = next(p for p in points if p["kind"] == "baseline")
        best = fastest_within(points, base["rel_rmse"])
        speedup = base["median_ms"] / best["median_ms"]
        verdict = "meets the aim" if speedup >= AIM_SPEEDUP else "below the aim"
        lines.append(
            f"  - {s['name']}: plain {fmt_ms(base['median_ms'])} ms at {fmt_err(base['rel_rmse'])}; "
            f"frontier {fmt_ms(best['median_ms'])} ms ({best['label']}, rel RMSE "
            f"{fmt_err(best['rel_rmse'])}): **{speedup:.2f}x**, {verdict}."
        )
    features = results.get("feature_cost", [])
    if features:
        lines.append(
            "- **What a scene feature costs where it is used** (issue 16): the demo cloud at "
            "max_error 0.01 with the feature against the same scene without it, median of the "
            "rounds' medians (timed alternately). Errors: the frame's predicted error (the "
            "features' own accuracy is tested against closed forms in `tests/gpu/test_clipping.cpp`, "
            "`tests/gpu/test_chromatic.cpp`, `tests/gpu/test_surface_term.cpp`, "
            "`tests/gpu/test_lights.cpp` and `tests/gpu/test_point_lights.cpp`). Several "
            "lights: each light is its own half-angle slicing at its share of the target (a "
            "dimmer light's looser; README, \"Several lights\"), the slices column lists each "
            "light's, and the predicted error is the sum's bound. Point and spot lights (their "
            "light pass is the light grid; README, \"Point and spot lights\"): also the error "
            "achieved against the CPU reference (every 4th pixel each way)."
        )
        lines.append("")
        lines.append("  | feature | ms | ratio | against | slices | light | predicted | achieved |")
        lines.append("  |---|---:|---:|---|---:|---:|---:|---:|")
        for f in features:
            achieved = f.get("achieved_error")
            lines.append(
                f"  | {f['feature']} | {fmt_ms(f['median_ms'])} | {f['ratio']:.2f}x | "
                f"{f.get('against', 'none')} | "
                f"{','.join(map(str, f['light_slices'])) if f.get('light_slices') else f['slices']} | "
                f"{f['light_resolution']} | {fmt_pred(f['predicted_error'])} | "
                f"{fmt_err(achieved) if achieved is not None else '-'} |"
            )
    fn = results.get("table_function_error", [])
    img = results.get("table_image_error", [])
    if fn or img:
        lines.append(
            "- **2D phase table against analytic HG** (renormalized). Function: the table's "
            "bilinear lookup emulated in double over theta (max relative error, and relative RMS "
            "weighted by solid angle). Frame: the backlit cloud rendered with g from the transfer "
            "function, table against per-sample analytic HG at the same plan (whole frame)."
        )
        lines.append("")
        lines.append("  | table | g | function max rel | function rel RMS | frame rel RMSE | frame max abs |")
        lines.append("  |---:|---:|---:|---:|---:|---:|")
        for f in fn:
            i = next((x for x in img if x["resolution"] == f["resolution"] and x["g"] == f["g"]), None)
            lines.append(
                f"  | {f['resolution']}x{f['resolution']} | {f['g']} | {fmt_err(f['max_rel_error'])} | "
                f"{fmt_err(f['rel_rms_error'])} | {fmt_err(i['rel_rmse']) if i else 'n/a'} | "
                f"{fmt_err(i['max_abs']) if i else 'n/a'} |"
            )
    return lines


def plain_numbers(axis):
    """Log-axis labels as 200, 500 rather than 2x10^2 (the spans here are one or two decades)."""
    axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))

    def minor(v, _):  # label 2x and 5x only, so a two-decade axis stays readable
        lead = round(v / 10 ** math.floor(math.log10(v))) if v > 0 else 0
        return f"{v:g}" if lead in (2, 5) else ""

    axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(minor))


def plot(scenes, by_scene, frontiers, results, path):
    panels = len(scenes) + (1 if results.get("table_function_error") else 0)
    cols = min(3, panels)
    rows = (panels + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.3 * rows), squeeze=False)
    for ax in axes.flat[panels:]:
        ax.set_visible(False)
    for ax, s in zip(axes.flat, scenes):
        points = by_scene[s["name"]]
        for kind, (marker, colour, label) in KIND_STYLE.items():
            pts = [p for p in points if p["kind"] == kind and math.isfinite(p["rel_rmse"])]
            if not pts:
                continue
            size = {"baseline": 110, "max_error": 150}.get(kind, 28)
            ax.scatter([p["rel_rmse"] for p in pts], [p["median_ms"] for p in pts], marker=marker,
                       s=size, c=colour, label=label, zorder=3 if kind in ("baseline", "max_error") else 2,
                       alpha=0.9 if kind in ("baseline", "max_error") else 0.7, edgecolors="none")
            if kind == "max_error":
                for p in pts:
                    ax.annotate(f"{p['target']:g}", (p["rel_rmse"], p["median_ms"]),
                                textcoords="offset points", xytext=(6, 4), fontsize=7)
        f = frontiers[s["name"]]
        # Fastest first, so error falls along f: between two frontier errors the time is the
        # slower point's (where="pre" draws segment i at point i + 1's time).
        ax.step([p["rel_rmse"] for p in f], [p["median_ms"] for p in f], where="pre",
                color="#333333", lw=1.2, label="Pareto frontier", zorder=1)
        floor = s.get("reference_self_check_rel_rmse", 0)
        if floor > 0:
            ax.axvline(floor, color="#999999", ls=":", lw=1, label="reference self-check")
        ax.set_xscale("log")
        ax.set_yscale("log")
        plain_numbers(ax.yaxis)
        ax.set_title(f"{s['name']}  ({'x'.join(map(str, s['dims']))}, {s['width']}x{s['height']})",
                     fontsize=10)
        ax.set_xlabel("relative RMSE (linear HDR)")
        ax.set_ylabel("median ms per frame")
        ax.grid(True, which="both", alpha=0.25)
    handles = {}
    for ax in axes.flat[: len(scenes)]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fn = results.get("table_function_error", [])
    if fn:
        ax = axes.flat[len(scenes)]
        for g, colour in ((0.9, "#4c72b0"), (0.99, "#c44e52")):
            rows_g = sorted((f for f in fn if f["g"] == g), key=lambda f: f["resolution"])
            ax.plot([f["resolution"] for f in rows_g], [f["max_rel_error"] for f in rows_g], "o-",
                    color=colour, label=f"g = {g}: max relative")
            ax.plot([f["resolution"] for f in rows_g], [f["rel_rms_error"] for f in rows_g], "o--",
                    color=colour, label=f"g = {g}: solid-angle RMS")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_title("2D phase table vs analytic HG (function)", fontsize=10)
        ax.set_xlabel("table rows = columns")
        ax.set_ylabel("relative error")
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=min(8, len(handles)),
               fontsize=8, frameon=False)
    fig.suptitle("Penumbra half-angle slicer: time against error (" + results["device"] + ")",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path, dpi=110)


def multiple_scattering_section(path):
    """The multiple-scattering rows (issue 18): how far single scattering, the slicer's model
    by default, is from the path-traced ground truth on a thick cloud; the slicer's
    multiple-scattering term (quality.multiple_scattering "on"), its error and its time; and
    what the ground truth costs."""
    with open(path) as f:
        ms = json.load(f)
    md = [
        "## Multiple scattering",
        "",
        f"`bench_multiple_scattering`: builtin cloud {ms['size']}^3 at {ms['side']}x{ms['side']}, "
        f"optical depth {ms['optical_depth']:.1f} through the centre, albedo {ms['albedo']:g}, "
        f"HG g = {ms['g']:g} (normalized), ambient 0. Ground truth: the path tracer "
        f"(`server/reference/path_tracer.h`, {ms['samples']} paths per pixel). The slicer renders "
        "at max_error 0.01, single scattering (SS) and with multiple scattering (MS: the diffuse "
        "light of flux-limited diffusion, `server/diffusion/diffusion.h`). Errors are relative "
        "RMSE over the volume's radiance against the path tracer, with its noise taken out "
        "(sqrt(rmse^2 - noise^2)); the tracer's noise is the RMS of its per-pixel standard "
        "errors over the RMS of its radiance, and its time for 1% noise extrapolates at "
        "1 / sqrt(paths). The MS frame time reuses the field (an orbit's frames); its first "
        "frame includes the field's solve.",
        "",
        "| lighting | SS frame ms | SS vs path tracer | MS frame ms | MS / SS time | MS first frame ms "
        "| MS vs path tracer | MS vs its CPU reference | tracer noise | tracer ms | tracer ms at 1% noise |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in ms["rows"]:
        md.append(
            f"| {r['lighting']} | {fmt_ms(r['slicer_ms'])} | {fmt_err(r['ss_vs_pt_denoised'])} | "
            f"{fmt_ms(r['ms_slicer_ms'])} | {r['ms_slicer_ms'] / r['slicer_ms']:.2f}x | "
            f"{fmt_ms(r['ms_slicer_first_ms'])} | {fmt_err(r['ms_slicer_vs_pt_denoised'])} | "
            f"{fmt_err(r['ms_slicer_vs_ms_ref'])} | {fmt_err(r['pt_noise'])} | "
            f"{fmt_ms(r['pt_ms'])} | {fmt_ms(r['pt_ms_at_1pct'])} |")
    md.append("")
    md.append("The issue's aim: MS within 10% of the path tracer where SS is 40% or more off, at "
              "no more than twice the SS frame's time.")
    md.append("")
    return md


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", required=True)
    parser.add_argument("--markdown", required=True)
    parser.add_argument("--plot", required=True)
    parser.add_argument("--command", default="tests/bench/report/run.sh")
    parser.add_argument("--multiple-scattering", default=None,
                        help="bench_multiple_scattering --json output (issue 18)")
    args = parser.parse_args()
    with open(args.results) as f:
        results = json.load(f)
    scenes = results["scenes"]
    by_scene = {s["name"]: [p for p in results["points"] if p["scene"] == s["name"]] for s in scenes}
    scenes = [s for s in scenes if by_scene[s["name"]]]
    frontiers = {name: pareto(points) for name, points in by_scene.items() if points}

    md = [
        "# Speed against error of the half-angle slicer",
        "",
        f"Regenerate with `{args.command}` (from the repository root; see the script for options).",
        "",
        f"- Device: {results['device']}; CPU: {results['cpu']}, {results['cores']} hardware threads.",
        f"- Run: {results['date']}, {results.get('wall_seconds', 0) / 60:.1f} minutes; "
        f"{results['frames']} timed frames per point after one warm-up frame"
        + (" (**quick run**: small scenes, few points)" if results.get("quick") else "") + ".",
        "- Time: `render_ms` (command recording, GPU work and readback), median and min. Error: "
        "against the double-precision CPU reference (`server/reference`, step "
        f"{results['reference_step_voxels']} voxel) on a strided pixel grid: relative RMSE of "
        "linear HDR RGB (over the RMS of the volume's own radiance: the reference rendered on a "
        "transparent background, then composited), max absolute error of any channel, PSNR of the 8-bit sRGB PNGs (the "
        "project's encoder) on the same pixels.",
        "- Timings on a shared 2-core machine are noisy: compare ratios within one run.",
    ]
    points = results["points"]
    if not any(p["preintegrated"] or p["space_skipping"] for p in points):
        md.append(
            "- In this run the renderer reported pre-integration and space skipping off on every "
            "point (requested on or not), so those rows differ only by timing noise."
        )
    if not any(p["predicted_error"] for p in points if p["kind"] == "max_error"):
        md.append("- The renderer reported no predicted error (0) for the max_error points.")
    md += [
        "",
        "## Headline figures",
        "",
    ]
    md += headline(scenes, by_scene, results)

    md += [
        "",
        "## quality.max_error check",
        "",
        "Achieved error at or under the target, and time within "
        f"{TIME_SLACK}x of the fastest explicit configuration (grid, precision, pre-integration or "
        "table point) that meets the target. Rows of the tables below that ran the same "
        "configuration (same slices, light, precision, phase path, pre-integration, skipping and "
        "light events or thin light: "
        "an axis point whose setting the automatic choice would have made anyway) count as one "
        "configuration measured several times, at the median of their times (`xN` after the "
        "label); the fastest of N noisy repeats would be biased low.",
        "",
        "The estimate's own cost is paid by the first frame of a scene and view (cached after): "
        "`est ms`, and as frames' worth (`est / frame`).",
        "",
        "| scene | target | slices | light | rel RMSE | predicted | error | ms | est ms | est / frame "
        "| best meeting target | ms | ratio | time |",
        "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---|---:|---:|---|",
    ]
    checks = max_error_checks(scenes, by_scene)
    for name, target, p, best, ratio, error_ok, time_ok in checks:
        est = p.get("estimate_ms") or 0.0
        est_cells = f"{fmt_ms(est)} | {est / p['median_ms']:.1f}" if est > 0 else "- | -"
        md.append(
            f"| {name} | {target:g} | {p['slices']} | {p['light_resolution']} | "
            f"{fmt_err(p['rel_rmse'])} | {fmt_pred(p['predicted_error'])} | "
            f"{'PASS' if error_ok else 'FAIL'} | {fmt_ms(p['median_ms'])} | {est_cells} | "
            f"{pooled_label(best) if best else 'no point meets it'} | "
            f"{fmt_ms(best['median_ms']) if best else '-'} | {f'{ratio:.2f}' if ratio else '-'} | "
            f"{'PASS' if time_ok else 'FAIL' if best else 'n/a'} |"
        )
    passed = sum(1 for c in checks if c[5] and c[6])
    md += ["", f"{passed} of {len(checks)} scene/target pairs pass both checks.", ""]

    if args.multiple_scattering:
        md += multiple_scattering_section(args.multiple_scattering)

    md += ["## Scenes", ""]
    for s in scenes:
        name = s["name"]
        points = by_scene[name]
        md += [
            f"### {name}",
            "",
            f"{s['description']}. Volume {'x'.join(map(str, s['dims']))}, frame "
            f"{s['width']}x{s['height']}. Plain baseline: {s['baseline_slices']} slices, light "
            f"{s['baseline_light_resolution']}. Reference: every {s['reference_stride']}-th pixel "
            f"({s['reference_pixels']} px), step {s.get('reference_step_voxels', results['reference_step_voxels'])} voxel; "
            "its own error (half step, 4x sparser grid) "
            f"{fmt_err(s['reference_self_check_rel_rmse'])}, below which differences are not "
            "meaningful. **F** marks the Pareto frontier; sorted by time.",
            "",
        ]
        md += scene_table(s, points, {id(p) for p in frontiers[name]})
        md.append("")
    md += [
        "## Plot",
        "",
        f"![time against error]({os.path.basename(args.plot)})",
        "",
        ("Quick run: every scene shrunk (volumes 48^3..64^3, frames 96..128 px). "
         if results.get("quick") else "") +
        "Full-run sizes: the demo cloud at the daemon's demo size (builtin cloud 128^3, 512x512, as "
        "`penumbra render` draws it); the other scenes 128^3..160^3 (the MRI at its own 33x41x25) "
        "at 256..384 pixels, so the full sweep stays near 15 minutes on 2 cores. The MRI is "
        "nibabel's anatomical.nii, read by the project's NIfTI loader.",
        "",
    ]
    with open(args.markdown, "w") as f:
        f.write("\n".join(md))
    plot(scenes, by_scene, frontiers, results, args.plot)


if __name__ == "__main__":
    main()
