#!/usr/bin/python3
"""Real frames solved with no field of view given, in one Python process, against the same frames
with the field known to 5 %: what a user handed a folder of unknown photographs meets.

    PYTHONPATH=build/python /usr/bin/python3 bench/blind_search.py DIR [DIR ...]

Each DIR holds images beside `<stem>.reference.json` (an independent solve). For every frame, in
the same loop: `starcal.solve` with `Camera.from_fov` of the reference field + 5 % (the known
field), and `FieldSearch((1, 60)).camera` then `starcal.solve` (no field; one FieldSearch for the
run, its databases loaded once). Each is timed REPEATS times per frame, interleaved, after one
untimed pass that loads what they cache. A solve is right when its image centre lies within 1 %
of the field's width of the reference's. Prints a line per frame, then the medians, the counts
and a control (numpy summing a 1280x960 array, in the same run).
"""
import json
import math
import pathlib
import statistics
import sys
import time

from control_workload import control_ms

REPEATS = 3
FIELDS = (1.0, 60.0)


def separation_deg(ra1, dec1, ra2, dec2):
    r = math.radians
    c = math.sin(r(dec1)) * math.sin(r(dec2)) + math.cos(r(dec1)) * math.cos(r(dec2)) * math.cos(r(ra1 - ra2))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def frames(dirs):
    for folder in dirs:
        for reference in sorted(pathlib.Path(folder).glob("*.reference.json")):
            ref = json.loads(reference.read_text())
            image = reference.with_name(reference.name.replace(".reference.json", ""))
            candidates = [p for p in reference.parent.iterdir() if p.name.startswith(image.name + ".") and p.suffix != ".json"]
            yield candidates[0] if candidates else image, ref


def verdict(solution, ref):
    if not solution.solved:
        return "not solved"
    if not ref.get("solved", False):
        return "wrong (no reference solve)"
    off = separation_deg(solution.centre_ra_deg, solution.centre_dec_deg, ref["centre_ra_deg"], ref["centre_dec_deg"])
    return "right" if off <= 0.01 * ref["fov_width_deg"] else f"wrong ({off:.3f} deg off)"


def main():
    import numpy as np
    import starcal

    t = time.perf_counter()
    search = starcal.FieldSearch(FIELDS)
    print(f"FieldSearch({FIELDS[0]:g}, {FIELDS[1]:g}): made in {time.perf_counter() - t:.2f} s")
    rows = []
    for path, ref in frames(sys.argv[1:]):
        pixels = starcal.load_image(str(path))
        height, width = pixels.shape
        known_fov = ref.get("fov_width_deg", 0.0) * 1.05
        known = starcal.Camera.from_fov(width, height, known_fov) if known_fov > 0 else None

        def known_solve():
            return starcal.solve(pixels, known) if known else None

        def blind_solve():
            try:
                camera = search.camera(pixels)
            except starcal.NoSolutionError:
                return None
            return starcal.solve(pixels, camera)

        known_solve(), blind_solve()  # loads each path's catalogs and databases
        times = {"known": [], "blind": []}
        results = {}
        for _ in range(REPEATS):
            for name, run in (("known", known_solve), ("blind", blind_solve)):
                t = time.perf_counter()
                results[name] = run()
                times[name].append((time.perf_counter() - t) * 1e3)
        row = {"image": path.name, "reference_solved": bool(ref.get("solved", False))}
        for name in ("known", "blind"):
            solution = results[name]
            row[name] = verdict(solution, ref) if solution is not None else "not solved"
            row[name + "_ms"] = statistics.median(times[name])
        rows.append(row)
        print(f"{row['image']:34s} known {row['known_ms']:8.2f} ms {row['known']:12s} blind {row['blind_ms']:8.2f} ms {row['blind']}")
    for name in ("known", "blind"):
        right = sum(r[name] == "right" for r in rows)
        wrong = sum(r[name].startswith("wrong") for r in rows)
        median = statistics.median(r[name + "_ms"] for r in rows)
        spread = [r[name + "_ms"] for r in rows]
        print(f"{name}: {right} of {len(rows)} frames right, {wrong} wrong; median {median:.2f} ms per frame "
              f"(range {min(spread):.2f}-{max(spread):.2f} ms)")
    missed = [r["image"] for r in rows if r["known"] == "right" and r["blind"] != "right"]
    print(f"solved with the field known but not blind: {len(missed)}" + (f" ({', '.join(missed)})" if missed else ""))
    print(f"control (numpy sum of 1280x960 float32): median {control_ms(np):.3f} ms")


if __name__ == "__main__":
    main()
