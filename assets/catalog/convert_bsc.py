#!/usr/bin/env python3
"""Convert xplanet's copy of the Yale Bright Star Catalogue into assets/catalog/bsc5.csv.

Run once; the output is committed so a fresh machine needs nothing extra:
    apt-get download xplanet && dpkg -x xplanet_*.deb x/
    python3 convert_bsc.py x/usr/share/xplanet/stars/BSC > bsc5.csv
Input lines: Dec (deg), RA (hours), Vmag, "name", HR, HD, SAO.
"""
import re
import sys

LINE = re.compile(r'^\s*(-?\d+\.\d+)\s+(\d+\.\d+)\s+(-?\d+\.\d+)\s+"([^"]*)"\s+(\d+)')


def main(path):
    rows = []
    with open(path, encoding="latin-1") as source:
        for text in source:
            if text.startswith("#") or not text.strip():
                continue
            match = LINE.match(text)
            if not match:
                sys.exit(f"{path}: cannot parse line: {text.rstrip()}")
            dec, ra_hours, vmag, name, hr = match.groups()
            name = " ".join(name.split())
            rows.append((int(hr), float(ra_hours) * 15.0, float(dec), float(vmag), name))
    rows.sort()
    print("hr,ra_deg,dec_deg,vmag,name")
    for hr, ra, dec, vmag, name in rows:
        print(f"{hr},{ra:.4f},{dec:.4f},{vmag:.2f},{name}")


if __name__ == "__main__":
    main(sys.argv[1])
