#!/usr/bin/env python3
"""docs/results.md from the raw outputs bench/results.sh collected (argv[1]); argv[2] is "1" for a
quick run. Every figure printed here is read from those files: none is typed in."""
import datetime
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

raw = Path(sys.argv[1])
quick = len(sys.argv) > 2 and sys.argv[2] == "1"


def load(name):
    path = raw / name
    return json.loads(path.read_text()) if path.exists() else None


def text(name):
    path = raw / name
    return path.read_text().rstrip("\n") if path.exists() else None


def machine():
    cpu = "unknown processor"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    memory_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return f"{os.cpu_count()} cores ({cpu}), {memory_gib:.0f} GiB, {platform.system()} {platform.release()}"


def commit():
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
        return head + (" with uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def seconds_range(prefix):
    times = sorted(float((raw / f"{prefix}_{k}.time").read_text().split()[-1]) for k in (1, 2, 3) if (raw / f"{prefix}_{k}.time").exists())
    return f"{times[0]:.2f}–{times[-1]:.2f} s" if times else "not measured"


out = []
emit = out.append
stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
emit("# Measured results")
emit("")
emit("Written by `bash bench/results.sh` from the outputs of the commands named in each section; "
     "nothing here is typed by hand. Run it again to measure your machine.")
emit("")
emit(f"- measured: {stamp}")
emit(f"- commit: {commit()}")
emit(f"- machine: {machine()}")
if quick:
    emit("- **quick run** (STARCAL_RESULTS_QUICK=1): small evaluations that check the script; not figures to quote")
emit("")

def minutes(seconds):
    whole = int(round(seconds))
    return f"{whole // 60} min {whole % 60} s" if whole >= 60 else f"{whole} s"


setup = load("setup_times.json")
emit("## Set-up (the README's two commands)")
emit("")
if setup:
    emit(f"Timed by `bash bench/setup_times.sh` on a fresh clone of commit {setup['commit']} with no further real frames beside it, "
         "the Debian packages already installed (a fresh machine adds their download):")
    emit("")
    emit(f"- the first (install, build `starcal`, run the main job): **{minutes(setup['first_command_s'])}**")
    emit(f"- the second (build the rest, run every test): **{minutes(setup['second_command_s'])}** ({setup['tests']})")
else:
    emit("Not timed in this run: `bash bench/setup_times.sh build/setup_times.json` times them on a fresh clone.")
emit("")

emit("## The worked example (README, \"Real cameras\")")
emit("")
emit("`starcal run --from-images cedar-frames/ --fov-deg 10.2 --out cedar-out --quiet`, on the four "
     "frames the README copies from `assets/real-frames`:")
emit("")
emit("```text")
emit(text("worked_example.txt") or "(not run)")
emit("```")
emit("")
emit("The same frames with no camera option at all, `starcal run --from-images cedar-frames/ --out cedar-search --quiet` "
     "(the search's line is on stderr):")
emit("")
emit("```text")
emit(text("worked_example_search.txt") or "(not run)")
emit("```")
emit("")

emit("## Whole-process times")
emit("")
emit("Three sittings of each, in turn; the control is a fixed workload (`eval-detect --random 20 --seed 1`) "
     "that shows how busy the machine was meanwhile.")
emit("")
emit("| command | wall time, range of 3 |")
emit("|---|---|")
emit(f"| `starcal run` (the main job on its defaults{', 10 frames in a quick run' if quick else ''}) | {seconds_range('main')} |")
emit(f"| control: `starcal eval-detect --random 20 --seed 1` | {seconds_range('control')} |")
emit("")

detect = load("eval_detect.json")
if detect:
    emit(f"## Detection: `starcal eval-detect --random {detect['frames']} --seed {detect['seed']}`")
    emit("")
    c = detect["centroid_snr_ge_20"]
    emit(f"- centroid method {detect['method']}; completeness at SNR ≥ 10: {100 * detect['completeness_snr_ge_10']:.2f} % "
         f"of {detect['stars_snr_ge_10']} stars; false detections {detect['false_detections_per_frame']:.3f} per frame")
    emit(f"- centroid error at SNR ≥ 20: {c['rms_per_axis_px']:.4f} px per axis over {c['stars']} stars, "
         f"{c['rms_per_axis_px'] / c['crlb_per_axis_px']:.3f} × the Cramér–Rao bound ({c['crlb_per_axis_px']:.4f} px)")
    emit(f"- detection time per frame, median: {detect['detect_ms_median']:.3f} ms")
    emit("")
    emit("| SNR | stars | completeness | rms per axis (px) | CRLB (px) | rms / CRLB |")
    emit("|---|---|---|---|---|---|")
    for b in detect["by_snr"]:
        if b["stars"]:
            emit(f"| {b['bin']} | {b['stars']} | {100 * b['completeness']:.1f} % | {b['rms_per_axis_px']:.4f} | "
                 f"{b['crlb_per_axis_px']:.4f} | {b['rms_over_crlb']:.3f} |")
    emit("")

for name, title in (("eval_identify.json", "Identification"),
                    ("eval_identify_false_and_dropped.json", "Identification with false and missing spots"),
                    ("eval_identify_false.json", "Identification with false spots"),
                    ("eval_identify_dropped.json", "Identification with missing spots")):
    e = load(name)
    if not e:
        continue
    flags = f"--random {e['frames']} --seed {e['seed']}"
    if e["false_spots_per_frame"]:
        flags += f" --false-spots {e['false_spots_per_frame']}"
    if e["drop_fraction"]:
        flags += f" --drop-fraction {e['drop_fraction']:g}"
    emit(f"## {title}: `starcal eval-identify {flags}`")
    emit("")
    emit(f"- solved {e['solved_correct_ge_5_matches']} of {e['frames']} frames with ≥ 5 right matches "
         f"({100 * e['solved_rate']:.2f} %); frames with a wrong match: {e['frames_with_any_wrong_match']}")
    emit(f"- boresight error median {e['boresight_error_arcsec_median']:.2f}″ (95 % {e['boresight_error_arcsec_p95']:.2f}″), "
         f"roll median {e['roll_error_arcsec_median']:.2f}″")
    emit(f"- time per frame: median {e['time_ms_median']:.2f} ms, 99 % {e['time_ms_p99']:.2f} ms; pattern database "
         f"{e['database_megabytes']:.1f} MB, {e['database_patterns']} patterns")
    emit("")

# No field given: the multiscale search.
blind_text = text("blind_search.txt")
blind_evals = [(name, load(f"eval_blind_{name}.json")) for name in ("he2016", "wide40", "narrow4", "narrow1.4")]
sizes = text("database_sizes.txt")
if blind_text or any(e for _, e in blind_evals) or sizes:
    emit("## No field given: the multiscale search")
    emit("")
    if blind_text:
        emit("Real frames in one Python process, `PYTHONPATH=build/python python3 bench/blind_search.py DIR...`: each frame "
             "solved with `Camera.from_fov` of the reference field + 5 % (known) and with `FieldSearch((1, 60)).camera` "
             "then `solve` (blind), interleaved, median of 3 after a pass that loads the databases. Right: the image centre "
             "within 1 % of the field of the reference solve.")
        emit("")
        emit("```text")
        emit(blind_text)
        emit("```")
        emit("")
    if any(e for _, e in blind_evals):
        emit("Rendered frames with no camera given, `eval-identify --sensor assets/sensors/S.json --random N --seed 35 --fov-deg 1:60`:")
        emit("")
        emit("| sensor | frames | solved | frames with a wrong match | identify median | p99 | max |")
        emit("|---|---|---|---|---|---|---|")
        for name, e in blind_evals:
            if not e:
                continue
            emit(f"| {name} | {e['frames']} | {100 * e['solved_rate']:.2f} % | {e['frames_with_any_wrong_match']} | "
                 f"{e['time_ms_median']:.2f} ms | {e['time_ms_p99']:.1f} ms | {e['time_ms_max']:.0f} ms |")
        emit("")
    runs = []
    for k in range(1, 10):
        seconds, frames = text(f"blind_run_{k}.time"), text(f"blind_run_{k}.frames")
        if seconds and frames:
            runs.append((float(seconds), int(frames)))
    if runs:
        emit("`starcal run --from-images DIR --quiet` with no camera option (the cache built), whole process: " +
             "; ".join(f"{sec:.2f} s for {n} frames ({sec / n:.2f} s per frame)" for sec, n in runs) + ".")
        emit("")
    if sizes:
        emit("Every database level of 1–60°, built afresh by `build/bench/database_sizes 1:60`:")
        emit("")
        emit("```text")
        emit(sizes)
        emit("```")
        emit("")

# A star tracker in motion and in clutter.
tracks = [(rate, load(f"eval_track_{rate}.json")) for rate in ("0.1", "0.5", "1")]
low = {mode: load(f"eval_low_signal_{mode}.json") for mode in ("tracked", "lost")}
clutter, clutter_detect = load("eval_identify_clutter.json"), load("eval_detect_clutter.json")
smeared = load("eval_detect_smeared.json")
if any(e for _, e in tracks) or clutter or smeared:
    emit("## A star tracker in motion and in clutter")
    emit("")
    emit("Rendered he2016 frames. Sequences turn about the camera's y axis; each is tracked from an acquisition "
         "(two frames before it at the sensor's own 200 ms, identified lost in space). A tracked frame counts as solved "
         "with ≥ 3 right matches, a lost-in-space one with ≥ 5.")
    emit("")
    if any(e for _, e in tracks):
        emit("| `eval-identify --rate-deg-s 0,W,0 --exposure-ms 100 --interval-ms 100 --track` | frames | solved | wrong | tracked | "
             "identify median, tracked | boresight median |")
        emit("|---|---|---|---|---|---|---|")
        for rate, e in tracks:
            if not e:
                continue
            t = e["tracking"]
            emit(f"| W = {rate} °/s | {e['frames']} | {100 * e['solved_rate']:.2f} % | {e['frames_with_any_wrong_match']} | "
                 f"{t['tracked_frames']} | {t['tracking_ms_median']:.3f} ms | {e['boresight_error_arcsec_median']:.1f}″ |")
        emit("")
    if low["tracked"] and low["lost"]:
        emit(f"Low signal: 3 ms exposures, {low['tracked']['frames']} frames in sequences of "
             f"{low['tracked']['sequence_frames']} (`--exposure-ms 3 --sequence-frames 10`), by the stars detection found on each frame:")
        emit("")
        emit("| stars on the frame | frames | tracked: solved | lost in space: solved |")
        emit("|---|---|---|---|")
        for t, l in zip(low["tracked"]["by_detected_stars"], low["lost"]["by_detected_stars"]):
            if not t["frames"]:
                continue
            label = f"{t['fewest']}–{t['most']}" if "most" in t else f"≥ {t['fewest']}"
            emit(f"| {label} | {t['frames']} | {100 * t['solved'] / t['frames']:.1f} % | {100 * l['solved'] / l['frames']:.1f} % |")
        emit(f"\nWrong: {low['tracked']['frames_with_any_wrong_match']} frames tracked, "
             f"{low['lost']['frames_with_any_wrong_match']} lost in space.")
        emit("")
    if clutter:
        emit(f"- Clutter, `eval-identify --random {clutter['frames']} --hot-pixels 500 --cosmic-rays 50`: solved "
             f"{100 * clutter['solved_rate']:.2f} %, frames with a wrong match {clutter['frames_with_any_wrong_match']}, "
             f"{clutter['rejected_per_frame_mean']:.0f} detections rejected per frame.")
    if clutter_detect:
        r = clutter_detect["rejected"]
        emit(f"- `eval-detect --random {clutter_detect['frames']} --hot-pixels 500 --cosmic-rays 50`: "
             f"{clutter_detect['false_detections_per_frame']:.2f} false spots per frame after rejection, "
             f"{r['spikes'] / clutter_detect['frames']:.0f} spikes and {r['tracks'] / clutter_detect['frames']:.1f} sharp tracks rejected "
             f"per frame; completeness at SNR ≥ 10 {100 * clutter_detect['completeness_snr_ge_10']:.2f} %.")
    if smeared:
        c = smeared["centroid_snr_ge_20"]
        emit(f"- Smeared stars, `eval-detect --random {smeared['frames']} --rate-deg-s 0,1,0 --exposure-ms 100` (5.2 px streaks): "
             f"centroid error at mid-exposure {c['rms_per_axis_px']:.3f} px per axis ({c['rms_per_axis_px'] * 2 ** 0.5:.3f} px radial) "
             f"over {c['stars']} isolated stars of SNR ≥ 20 not cut by the detector's edge; detection {smeared['detect_ms_median']:.1f} ms "
             "per frame.")
    for name, label in (("smeared_run", "smeared"), ("still_run", "still (control)")):
        fit = load(f"{name}/calibration_joint_all.json")
        if fit:
            emit(f"- Calibration of {fit['frames']} {label} frames (`run --frames {fit['frames']} --seed 27 "
                 f"{'--rate-deg-s 0,1,0 ' if name == 'smeared_run' else ''}--exposure-ms 100`), joint model: f error "
                 f"{1000 * fit['error_vs_truth']['f_mm']:+.2f} µm (standard error {1000 * fit['parameters']['f_mm']['standard_error']:.2f} µm).")
    emit("")

rows = load("experiment/table.json")
if rows:
    emit("## The paper's Table 2 through the whole pipeline: `starcal experiment he2016`")
    emit("")
    emit("| variant | model | selection | seeds × frames | pairs | Δf estimated (mm) | error (µm) | spread over seeds (µm) | paper Δf (mm) |")
    emit("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if not r.get("determined", True):
            emit(f"| {r['variant']} | {r['model']} | {r['selection']} | | | not determined: {r['reason']} | | | |")
            continue
        paper = f"{r['paper_df_mm']:.4f}" if r.get("paper_df_mm", -1) >= 0 else ""
        emit(f"| {r['variant']} | {r['model']} | {r['selection']} | {r['seeds']} × {r['frames']} | {r['pairs']} | "
             f"{r['estimated_df_mm']:.4f} | {1e3 * r['error_mm']:+.1f} | {1e3 * r['spread_over_seeds_mm']:.1f} | {paper} |")
    emit("")
    paper_md = raw / "experiment" / "paper.md"
    if paper_md.exists():
        emit("The paper's own computation (per-frame fits averaged), from `paper.md` beside the table:")
        emit("")
        for line in paper_md.read_text().splitlines():
            emit(line.replace("# ", "### ", 1) if line.startswith("# ") else line)
        emit("")

decentering = load("experiment_decentering/table.json")
if decentering:
    emit("## An unmodelled decentering: `starcal experiment decentering`")
    emit("")
    t = decentering["true_camera"]["distortion"]
    emit(f"The he2016 camera with its radial term as k1 = {t['k1']:.4f} and decentering p1 = {t['p1']:.1e}, "
         f"p2 = {t['p2']:.1e} (OpenCV's units), fitted four ways; errors against the truth, mean ± spread over the seeds.")
    emit("")
    emit("| fit | seeds | f error (µm) | σ(f) (µm) | cx error (µm) | cy error (µm) | p1 | p2 | rms after (″) | Brown–Conrady chosen |")
    emit("|---|---|---|---|---|---|---|---|---|---|")
    for r in decentering["rows"]:
        if not r["determined_seeds"]:
            emit(f"| {r['fit']} | 0 | not determined: {r['reason']} | | | | | | | |")
            continue
        brown = r["fit"] not in ("paper (f, cx, cy)", "radial")
        p1 = f"{r['p1']['mean']:.2e} ± {r['p1']['spread']:.1e}" if brown else "(0)"
        p2 = f"{r['p2']['mean']:.2e} ± {r['p2']['spread']:.1e}" if brown else "(0)"
        emit(f"| {r['fit']} | {r['determined_seeds']} | {r['f_error_um']['mean']:+.3f} ± {r['f_error_um']['spread']:.3f} | "
             f"{r['f_standard_error_um']:.3f} | {r['cx_error_um']['mean']:+.2f} ± {r['cx_error_um']['spread']:.2f} | "
             f"{r['cy_error_um']['mean']:+.2f} ± {r['cy_error_um']['spread']:.2f} | {p1} | {p2} | "
             f"{r['rms_after_arcsec']['mean']:.3f} | {r['brown_conrady_chosen']} of {r['determined_seeds']} |")
    emit("")

ground = load("experiment_ground/table.json")
if ground:
    emit("## The sky a ground test sees: `starcal experiment ground`")
    emit("")
    emit(f"The he2016 camera rendered through the atmosphere ({ground['corrections']}), boresights at each altitude, "
         "azimuths and rolls random, calibrated with the joint radial model against each frame's observed sky (with the "
         "corrections) and against the catalog places (without); errors against the truth, mean ± spread over the seeds. "
         "For scale: the paper's Table 2 gives 11.6 µm as its best focal error (case 1).")
    emit("")
    emit("| altitude | identified | f error with (µm) | σ(f) with (µm) | cx, cy error with (µm) | f error without (µm) | "
         "σ(f) without (µm) | cx, cy error without (µm) | rms after with / without (″) |")
    emit("|---|---|---|---|---|---|---|---|---|")
    for r in ground["rows"]:
        w, wo = r["observed_sky"], r["catalog_places"]
        emit(f"| {r['altitude_deg']:.0f}° | {r['frames_identified']} of {r['frames']} | "
             f"{w['f_error_um']['mean']:+.3f} ± {w['f_error_um']['spread']:.3f} | {w['f_standard_error_um']:.3f} | "
             f"{w['cx_error_um']['mean']:+.2f}, {w['cy_error_um']['mean']:+.2f} | "
             f"{wo['f_error_um']['mean']:+.2f} ± {wo['f_error_um']['spread']:.2f} | {wo['f_standard_error_um']:.3f} | "
             f"{wo['cx_error_um']['mean']:+.2f}, {wo['cy_error_um']['mean']:+.2f} | "
             f"{w['rms_after_arcsec']['mean']:.2f} / {wo['rms_after_arcsec']['mean']:.2f} |")
    emit("")

against_astropy = load("observed_sky_vs_astropy.json")
if against_astropy:
    cases = against_astropy["cases"]
    emit("## Observed places against astropy: `bench/observed_sky_vs_astropy.py`")
    emit("")
    emit(f"{against_astropy['stars']} catalog stars at {len(cases)} sites and times, starcal.Sky against astropy's AltAz "
         "frame with the same air and Earth orientation (stars above 10°): largest difference "
         f"{max(c['largest_mas'] for c in cases):.2e} mas, median of the cases' medians "
         f"{sorted(c['median_mas'] for c in cases)[len(cases) // 2]:.2e} mas "
         f"({min(c['stars_above_10_deg'] for c in cases)}–{max(c['stars_above_10_deg'] for c in cases)} stars a case).")
    emit("")

mirror = load("eval_identify_mirror.json")
if mirror:
    emit("## Mirror images: `starcal eval-identify --mirror`")
    emit("")
    emit(f"- every frame flipped left-right: {mirror['solved_correct_ge_5_matches']} of {mirror['frames']} identified as mirror "
         f"images with every match right ({100 * mirror['solved_rate']:.2f} %); frames with a wrong match: "
         f"{mirror['frames_with_any_wrong_match']}; time per frame median {mirror['time_ms_median']:.2f} ms")
    emit("")

fisheyes = [(field, load(f"eval_identify_fisheye{field}.json")) for field in (120, 180)]
if any(e for _, e in fisheyes):
    emit("## Fisheyes: `starcal eval-identify --sensor assets/sensors/fisheyeN.json`, `starcal run --sensor … --frames 20`")
    emit("")
    emit("Rendered all-sky cameras (cv::fisheye's model, k1 = 0.02, k2 = −0.005, principal point 10 px off), identified from a nominal "
         "camera 2 % short without distortion; the recommended calibration of 20 frames against the truth.")
    emit("")
    emit("| field | frames | identified, every match right | frames with a wrong match | time per frame median (ms) | "
         "f error (µm) | f error (%) | principal point error (px) | k1 error |")
    emit("|---|---|---|---|---|---|---|---|---|")
    for field, e in fisheyes:
        if not e:
            continue
        run = raw / f"fisheye_run_{field}" / "calibration_joint_all.json"
        cells = ["", "", "", ""]
        if run.exists():
            c = json.loads(run.read_text())
            err = c["error_vs_truth"]
            f_mm = c["parameters"]["f_mm"]["value"]
            pitch = c["camera"]["pitch_mm"]
            cells = [f"{err['f_mm'] * 1e3:+.3f}", f"{100 * err['f_mm'] / (f_mm - err['f_mm']):+.4f}",
                     f"{math.hypot(err['cx_mm'], err['cy_mm']) / pitch:.3f}", f"{err.get('k1', float('nan')):+.2e}"]
        emit(f"| {field}° | {e['frames']} | {e['solved_correct_ge_5_matches']} ({100 * e['solved_rate']:.2f} %) | "
             f"{e['frames_with_any_wrong_match']} | {e['time_ms_median']:.1f} | " + " | ".join(cells) + " |")
    emit("")

model_runs = sorted(p for p in raw.glob("models_*") if p.is_dir())
if model_runs:
    emit("## The camera model each real camera's data choose: `starcal run --from-images DIR` (no camera given)")
    emit("")
    emit("Each camera (image size) of each folder; the robust residual (1.4826 × median pair angle error) after each model's "
         "fit, Wald's statistic of p1, p2 and its threshold 2 ln n, as `model_choice` in each calibration JSON "
         "(cameras with fewer than 3 identified frames marked).")
    emit("")
    emit("| folder | camera | frames | stars | radial σ (″) | Brown–Conrady σ (″) | Wald (threshold) | chosen |")
    emit("|---|---|---|---|---|---|---|---|")
    for run in model_runs:
        folder = run.name.split("_", 2)[2]
        for calibration in sorted(run.glob("*/calibration_joint_all.json")) + sorted(run.glob("calibration_joint_all.json")):
            c = json.loads(calibration.read_text())
            choice = c.get("model_choice")
            if not choice:  # the distortion itself undetermined, or a model named: no choice made
                camera = calibration.parent.name if calibration.parent != run else "one size"
                emit(f"| {folder} | {camera} | {c['frames']} | {c['stars']} | | | | no choice: {c['note'] or c['model']} |")
                continue
            by_model = {m["model"]: m for m in choice["candidates"]}
            radial, brown = by_model.get("radial", {}), by_model.get("brown_conrady", {})
            sigma = lambda m: f"{m['robust_sigma_arcsec']:.3f}" if "robust_sigma_arcsec" in m else m.get("not_fitted", "")
            wald = f"{choice['wald_statistic']:.1f} ({choice['threshold']:.1f})" if choice.get("threshold") else ""
            camera = calibration.parent.name if calibration.parent != run else "one size"
            frames = c["frames"] if c["frames"] >= 3 else f"{c['frames']} (fewer than 3)"
            emit(f"| {folder} | {camera} | {frames} | {c['stars']} | {sigma(radial)} | {sigma(brown)} | {wald} | {choice['chosen']} |")
    emit("")

reals = sorted(raw.glob("eval_real_*.json"))
if reals:
    emit("## Real frames: `starcal eval-real DIR`")
    emit("")
    emit("Each frame against the independent solve beside it (`<stem>.reference.json`); the folders by name.")
    emit("")
    for path in reals:
        name = path.stem[len("eval_real_"):]
        console = text(f"eval_real_{name}.txt")
        label = name.split("_", 1)[1]
        emit("### the frames shipped in `assets/real-frames`" if label == "shipped" else f"### a further set: {label}")
        emit("")
        emit("```text")
        emit(console or "(no output)")
        emit("```")
        emit("")

benches = [(p.stem, json.loads(p.read_text())) for p in sorted(raw.glob("bench_*.json")) if p.stat().st_size]
if benches:
    emit("## Benchmarks (Google Benchmark, `build/bench/*`)")
    emit("")
    emit("Median and range over the repetitions, one core.")
    emit("")
    emit("| benchmark | median | min–max |")
    emit("|---|---|---|")
    for name, data in benches:
        runs = {}
        for b in data.get("benchmarks", []):
            if b.get("run_type") == "iteration":
                runs.setdefault(b["run_name"], []).append((b["real_time"], b["time_unit"]))
        for run, values in runs.items():
            times = sorted(v for v, _ in values)
            unit = values[0][1]
            emit(f"| `{name}/{run}` | {times[len(times) // 2]:.3g} {unit} | {times[0]:.3g}–{times[-1]:.3g} {unit} |")
    emit("")

print("\n".join(out))
