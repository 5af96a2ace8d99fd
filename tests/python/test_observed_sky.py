"""The observed sky against astropy: starcal's observed places (ERFA through starcal.Sky) of 1 000
catalog stars at 10 sites and times agree with astropy's AltAz frame, for the same air and the
same Earth orientation, to 10 mas; and the sky reaches the pipeline (solve, calibrate)."""
import math
import pathlib

import numpy as np
import pytest

import starcal

astropy = pytest.importorskip("astropy")
from astropy import units as u  # noqa: E402
from astropy.coordinates import AltAz, EarthLocation, SkyCoord  # noqa: E402
from astropy.time import Time  # noqa: E402
from astropy.utils import iers  # noqa: E402

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]

# Sites from the equator to the Arctic, sea level to a mountain; times in the span of the IERS-B
# table astropy bundles (so that no download is needed), nights and days, both seasons.
SITES_AND_TIMES = [
    ((40.0, -105.3, 1650.0), "2018-01-15T03:10:00", 830.0, -5.0, 0.2),
    ((-30.17, -70.8, 2200.0), "2019-06-21T02:00:00", 780.0, 8.0, 0.1),
    ((19.82, -155.47, 4200.0), "2017-09-03T10:30:00", 615.0, 2.0, 0.05),
    ((51.48, 0.0, 45.0), "2016-12-24T22:00:00", 1015.0, 1.0, 0.9),
    ((0.0, 36.8, 1800.0), "2015-03-21T20:00:00", 820.0, 15.0, 0.6),
    ((69.65, 18.96, 10.0), "2014-02-01T00:00:00", 1002.0, -20.0, 0.7),
    ((-33.9, 18.4, 0.0), "2013-07-10T19:45:00", 1020.0, 12.0, 0.8),
    ((35.68, 139.7, 40.0), "2012-11-11T13:00:00", 1010.0, 10.0, 0.5),
    ((28.76, -17.88, 2400.0), "2011-05-05T23:59:59", 760.0, 6.0, 0.15),
    ((-45.0, 170.0, 300.0), "2010-08-30T09:15:30", 980.0, 4.0, 0.55),
]


def catalog_stars(count):
    """`count` stars of the bundled catalog spread over the whole sky (every k-th in its RA order),
    at its own RA and Dec (J2000)."""
    table = np.genfromtxt(REPOSITORY / "assets" / "catalog" / "bsc5.csv", delimiter=",", names=True, dtype=None,
                          encoding="utf-8", usecols=(1, 2))
    stride = len(table) // count
    return (np.asarray(table["ra_deg"][::stride][:count], float), np.asarray(table["dec_deg"][::stride][:count], float))


def separation_mas(az1, alt1, az2, alt2):
    a1, e1, a2, e2 = (np.radians(x) for x in (az1, alt1, az2, alt2))
    # The haversine form: exact at the tiny angles compared here.
    hav = np.sin((e2 - e1) / 2) ** 2 + np.cos(e1) * np.cos(e2) * np.sin((a2 - a1) / 2) ** 2
    return np.degrees(2 * np.arcsin(np.sqrt(hav))) * 3.6e6


def differences_from_astropy(site, time, pressure, temperature, humidity, ra, dec):
    """starcal's observed places of the stars against astropy's AltAz frame for the same air and the
    Earth orientation astropy uses (given to starcal too): the stars above 10 degrees (lower down,
    refraction models are not meant to agree) and their differences, mas."""
    iers.conf.auto_download = False  # the bundled IERS-B table: no network
    obstime = Time(time, scale="utc")
    dut1 = float(obstime.delta_ut1_utc)
    xp, yp = (float(v.to_value(u.arcsec)) for v in iers.earth_orientation_table.get().pm_xy(obstime))
    location = EarthLocation.from_geodetic(lon=site[1] * u.deg, lat=site[0] * u.deg, height=site[2] * u.m)
    frame = AltAz(obstime=obstime, location=location, pressure=pressure * u.hPa, temperature=temperature * u.deg_C,
                  relative_humidity=humidity, obswl=0.55 * u.micron)
    theirs = SkyCoord(ra=ra * u.deg, dec=dec * u.deg, frame="icrs").transform_to(frame)
    sky = starcal.Sky(site=site, time=time, pressure_hpa=pressure, temperature_c=temperature, humidity=humidity,
                      wavelength_um=0.55, dut1_s=dut1, polar_motion_arcsec=(xp, yp))
    az, alt = sky.observed_places(ra, dec)
    up = theirs.alt.deg > 10.0
    return int(up.sum()), separation_mas(az[up], alt[up], theirs.az.deg[up], theirs.alt.deg[up])


@pytest.mark.parametrize("site,time,pressure,temperature,humidity", SITES_AND_TIMES)
def test_observed_places_agree_with_astropy_altaz_to_10_mas(site, time, pressure, temperature, humidity):
    ra, dec = catalog_stars(1000)
    assert len(ra) == 1000
    up, difference = differences_from_astropy(site, time, pressure, temperature, humidity, ra, dec)
    assert up > 200
    assert difference.max() <= 10.0, f"{site} {time}: largest difference {difference.max():.2f} mas"
    print(f"{site} {time}: {up} stars above 10 deg, largest difference {difference.max():.2e} mas, "
          f"median {np.median(difference):.2e} mas")


def test_a_sky_says_its_corrections_and_refuses_what_it_cannot_place():
    sky = starcal.Sky(site=(40.0, -105.0, 1600.0), time="2024-03-20T03:00:00")
    assert "refraction (835" in sky.corrections
    with pytest.raises(ValueError, match="site"):
        starcal.Sky(site=(95.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="UTC"):
        starcal.Sky(site=(40.0, 0.0, 0.0), time="2024-03-20T03:00:00+01:00")
    with pytest.raises(ValueError, match="time and a site"):
        starcal.Sky(site=(40.0, 0.0, 0.0)).observed_places(np.array([10.0]), np.array([20.0]))


def test_a_rendered_ground_frame_solves_and_calibrates_against_its_observed_sky():
    camera = starcal.Camera.load(str(REPOSITORY / "assets" / "sensors" / "he2016.json"))
    sky = starcal.Sky(site=(40.0, -105.0, 1600.0), time="2024-03-20T03:00:00")
    # A pointing 35 degrees up in that sky: Orion's region at 03:00 UTC in March is setting in the west.
    solutions = []
    for seed, (ra, dec, roll) in enumerate([(84.0, 2.0, 10.0), (95.0, 10.0, 200.0), (70.0, 15.0, 95.0)], start=1):
        image, truth = starcal.render(camera, ra, dec, roll, seed, sky=sky)
        assert truth["sky"]["time_utc"] == "2024-03-20T03:00:00"
        star = truth["stars"][0]
        moved = math.hypot(star["x_px"] - star["catalog_x_px"], star["y_px"] - star["catalog_y_px"])
        assert 0.05 < moved < 5.0  # refraction and aberration at this pixel scale
        solution = starcal.solve(image, camera, sky=sky)
        assert solution.solved
        assert solution.sky["site"]["latitude_deg"] == 40.0
        solutions.append(solution)
    observed = starcal.calibrate(solutions)
    catalog = starcal.calibrate(solutions, sky_model="catalog")
    assert observed.sky.startswith("observed sky (3 frames)")
    assert catalog.sky.startswith("catalog places, as asked")
