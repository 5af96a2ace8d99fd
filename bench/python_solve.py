#!/usr/bin/python3
"""starcal from Python, timed as a Python user meets it: `import starcal`, then `starcal.solve` on
real frames in a Python loop with the camera's pattern database cached on its Camera, then the
same batch on one and on two threads (the GIL is released while a frame is solved).

    PYTHONPATH=build/python /usr/bin/python3 bench/python_solve.py [FRAMES_DIR]

FRAMES_DIR defaults to assets/real-frames (the cedar frames: 507/512 px square at about 10.2 deg,
1280x960 at about 10.95 deg). Prints the median and range of each; a control (numpy summing a
1280x960 array, measured in the same run) shows how loaded the machine was.
"""
import concurrent.futures
import pathlib
import statistics
import subprocess
import sys
import time

from control_workload import control_ms

HERE = pathlib.Path(__file__).resolve().parent
FRAMES = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else HERE.parent / "assets" / "real-frames")
REPEATS = 7


def import_time_ms():
    """`import starcal` in a fresh interpreter, min of REPEATS (the first pays the disk cache)."""
    times = []
    for _ in range(REPEATS):
        out = subprocess.run([sys.executable, "-c", "import time; t = time.perf_counter(); import starcal; "
                              "print((time.perf_counter() - t) * 1e3)"], capture_output=True, text=True, check=True)
        times.append(float(out.stdout))
    return times


def frames_by_size(starcal):
    """The frames of FRAMES grouped by size, each group with one Camera (field from its size)."""
    groups = {}
    for path in sorted(FRAMES.glob("*.jpg")) + sorted(FRAMES.glob("*.png")):
        pixels = starcal.load_image(str(path))
        height, width = pixels.shape
        groups.setdefault((width, height), []).append((path.name, pixels))
    return groups


def field_for(width):
    # The cedar camera: 10.2 deg across 507/512 px, 10.95 deg across 1280 px (INDEX.md).
    return 10.95 if width >= 1000 else 10.2


def main():
    import numpy as np
    import starcal

    imports = import_time_ms()
    print(f"import starcal: min {min(imports):.1f} ms, median {statistics.median(imports):.1f} ms, max {max(imports):.1f} ms")
    print(f"control (numpy sum of 1280x960 float32): median {control_ms(np):.3f} ms")
    batch = []
    for (width, height), frames in frames_by_size(starcal).items():
        camera = starcal.Camera.from_fov(width, height, field_for(width))
        for _, pixels in frames:  # loads the catalog and every pattern database the frames need, once
            starcal.solve(pixels, camera, max_value=255)
        per_frame = []
        for _ in range(REPEATS):
            for name, pixels in frames:
                t = time.perf_counter()
                solution = starcal.solve(pixels, camera, max_value=255)
                per_frame.append((time.perf_counter() - t) * 1e3)
        solved = sum(starcal.solve(pixels, camera, max_value=255).solved for _, pixels in frames)
        print(f"solve {width}x{height}: {len(frames)} frames ({solved} solved) x {REPEATS}: median "
              f"{statistics.median(per_frame):.2f} ms, range {min(per_frame):.2f}-{max(per_frame):.2f} ms")
        batch += [(camera, pixels) for _, pixels in frames]
    batch *= 4

    def solve_all(threads):
        t = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda item: starcal.solve(item[1], item[0], max_value=255), batch))
        return time.perf_counter() - t

    one = [solve_all(1) for _ in range(3)]
    two = [solve_all(2) for _ in range(3)]
    print(f"batch of {len(batch)} frames: 1 thread {min(one):.3f} s, 2 threads {min(two):.3f} s (min of 3): "
          f"{min(one) / min(two):.2f}x")


if __name__ == "__main__":
    main()
