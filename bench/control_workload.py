"""The control workload the Python benchmarks time beside their own (numpy summing a 1280x960
float32 array, median of 50): how loaded the machine was while they ran."""
import statistics
import time


def control_ms(np):
    a = np.ones((960, 1280), dtype=np.float32)
    times = []
    for _ in range(50):
        t = time.perf_counter()
        a.sum()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)
