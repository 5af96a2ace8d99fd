"""starcal's observed places (starcal.Sky, ERFA) against astropy's AltAz frame: 1 000 catalog stars at
the ten sites and times of tests/python/test_observed_sky.py, the same air and Earth orientation.
Writes one JSON object: per case the stars above 10 degrees and the largest and median difference.

    PYTHONPATH=build/python /usr/bin/python3 bench/observed_sky_vs_astropy.py OUT.json
"""
import json
import pathlib
import sys

import numpy as np

REPOSITORY = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY / "tests" / "python"))

import starcal  # noqa: E402,F401  (the module the test imports: build/python on PYTHONPATH)
from test_observed_sky import SITES_AND_TIMES, catalog_stars, differences_from_astropy  # noqa: E402


def main(out):
    ra, dec = catalog_stars(1000)
    cases = []
    for site, time, pressure, temperature, humidity in SITES_AND_TIMES:
        up, difference = differences_from_astropy(site, time, pressure, temperature, humidity, ra, dec)
        cases.append({"site": site, "time_utc": time, "pressure_hpa": pressure, "stars_above_10_deg": up,
                      "largest_mas": float(difference.max()), "median_mas": float(np.median(difference))})
    pathlib.Path(out).write_text(json.dumps({"stars": len(ra), "cases": cases}, indent=1))


if __name__ == "__main__":
    main(sys.argv[1])
