"""The starcal Python module, specified by its tests.

Each test states one promise of the module (docs/python.md). The promise that matters most is one
answer whatever the door: the same frame and camera give, from Python, the spots, identification,
WCS header and calibration the command line writes, value for value (only the spots file's name
differs: there is none). It is checked against the starcal binary itself ($STARCAL_BINARY) on every
real frame of $STARCAL_REAL_FRAMES_DIR (else $STARCAL_REAL_FRAMES, ../shared/real-frames when it is
beside the checkout, else the shipped assets/real-frames), with the camera guessed as eval-real
guesses it: the reference's focal length 3 % long, given as a field of view.
"""
import concurrent.futures
import dataclasses
import functools
import json
import math
import os
import pathlib
import re
import struct
import zlib
import subprocess
import sys
import threading
import time

import pytest

np = pytest.importorskip("numpy", reason="python3-numpy is not installed: the module's frames and spots are numpy arrays")
import starcal  # noqa: E402  (after numpy: without it nothing here can run)

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]
HE2016 = REPOSITORY / "assets" / "sensors" / "he2016.json"


# ------------------------------------------------------------------ the real frames and the CLI


def real_frames_dir():
    for variable in ("STARCAL_REAL_FRAMES_DIR", "STARCAL_REAL_FRAMES"):
        if os.environ.get(variable):
            return pathlib.Path(os.environ[variable])
    shared = REPOSITORY.parent / "shared" / "real-frames"
    return shared if (shared / "INDEX.md").exists() else REPOSITORY / "assets" / "real-frames"


@dataclasses.dataclass(frozen=True)
class Frame:
    stem: str
    image: str  # the path, as given to the CLI and recorded by both
    width: int
    height: int
    reference_solved: bool
    fov_deg: float  # eval-real's guess: the reference's focal length 3 % long


def frames_with_guesses(directory):
    """The frames with a <stem>.reference.json beside them, as eval-real takes them: a negative
    frame (no solve) borrows the focal length of the first solved frame of its size."""
    references = []
    for path in sorted(directory.glob("*.reference.json")):
        reference = json.loads(path.read_text())
        references.append((path.name[: -len(".reference.json")], reference))
    focal_of_size = {}
    for _, reference in references:
        if reference.get("solved"):
            focal_of_size.setdefault((reference["width_px"], reference["height_px"]), reference["focal_px"])
    frames = []
    for stem, reference in references:
        size = (reference["width_px"], reference["height_px"])
        focal_px = reference["focal_px"] if reference.get("solved") else focal_of_size.get(size)
        if focal_px is None:
            continue
        fov_deg = 2.0 * math.degrees(math.atan(0.5 * size[0] / (1.03 * focal_px)))
        frames.append(Frame(stem, str(directory / reference["image"]), *size, bool(reference.get("solved")), fov_deg))
    return frames


FRAMES = frames_with_guesses(real_frames_dir())
FRAME_IDS = [frame.stem for frame in FRAMES]
SOLVABLE = [frame for frame in FRAMES if frame.reference_solved]

# Frames of one camera calibrated together: the README's worked example (four 507 px frames of the
# shipped camera, --fov-deg 10.2) and the three PiFinder frames of ../shared (the first one's guess).
GROUPS = {
    "cedar_507px": (["cedar_crappy", "cedar_orion2", "cedar_orion_trees", "cedar_roof"], 10.2),
    "pifinder": (["pifinder_orion_bad", "pifinder_pifinder_debug", "pifinder_pifinder_debug_01"], None),
}
PRESENT_GROUPS = [name for name, (stems, _) in GROUPS.items() if all(stem in FRAME_IDS for stem in stems)]


def frame_named(stem):
    return next(frame for frame in FRAMES if frame.stem == stem)


def exact(value):
    """A float as the CLI must be given it to parse the same double (17 significant digits)."""
    return f"{value:.17g}"


@dataclasses.dataclass(frozen=True)
class Sidecars:
    spots: pathlib.Path
    identification: pathlib.Path
    wcs: pathlib.Path


class CommandLine:
    """The starcal binary, run as a user runs it; each frame's outputs are made once a session."""

    def __init__(self, binary, folder):
        self.binary = binary
        self.folder = folder
        self._identified = {}

    def run(self, *arguments, ok=(0,)):
        completed = subprocess.run([self.binary, *map(str, arguments)], capture_output=True, text=True)
        assert completed.returncode in ok, (
            f"starcal {' '.join(map(str, arguments))}: exit {completed.returncode}\n{completed.stdout}{completed.stderr}")
        return completed

    def detect_and_identify(self, frame, fov_deg):
        """`starcal detect FRAME --fov-deg W` then `starcal identify FRAME.spots.json --fov-deg W`."""
        key = (frame.stem, fov_deg)
        if key not in self._identified:
            out = self.folder / f"{frame.stem}-{len(self._identified)}"
            self.run("detect", frame.image, "--fov-deg", exact(fov_deg), "--quiet", "--out", out)
            spots = out / f"{frame.stem}.spots.json"
            self.run("identify", spots, "--fov-deg", exact(fov_deg), "--quiet", "--out", out)
            self._identified[key] = Sidecars(spots, out / f"{frame.stem}.id.json", out / f"{frame.stem}.wcs")
        return self._identified[key]


@pytest.fixture(scope="session")
def cli(starcal_binary, tmp_path_factory):
    return CommandLine(starcal_binary, tmp_path_factory.mktemp("cli"))


@functools.lru_cache(maxsize=None)
def camera_for(width, height, fov_deg):
    """One Camera per camera, as a user keeps one: it loads the catalog and database once."""
    return starcal.Camera.from_fov(width, height, fov_deg)


@functools.lru_cache(maxsize=None)
def frame_pixels(image):
    """A frame's array as load_image gives it, and the max_value that says what the array cannot:
    every real frame is an 8-bit file, and a colour one's luminance comes as float32."""
    pixels = starcal.load_image(image)
    pixels.setflags(write=False)  # shared between tests
    return pixels, (255.0 if pixels.dtype == np.float32 else None)


def solve_frame(frame, camera=None, name=None):
    pixels, max_value = frame_pixels(frame.image)
    camera = camera or camera_for(frame.width, frame.height, frame.fov_deg)
    return starcal.solve(pixels, camera, max_value=max_value, name=frame.image if name is None else name)


def read_json(path):
    return json.loads(pathlib.Path(path).read_text())


def without_spots_file(identification):
    return {key: value for key, value in identification.items() if key != "spots_file"}


SPOT_NUMBERS = ("x_px", "y_px", "flux", "peak", "snr", "npix")


def assert_same_spots(spots, spots_json):
    """A spots array holds exactly the spots of a .spots.json, in its order."""
    written = spots_json["spots"]
    assert len(spots) == len(written)
    for field in SPOT_NUMBERS:
        assert spots[field].tolist() == [spot[field] for spot in written], field
    flags = [starcal.SPOT_SATURATED * spot["saturated"] | starcal.SPOT_BLENDED * spot["blended"]
             | starcal.SPOT_CLUTTERED * spot["cluttered"] for spot in written]
    assert spots["flags"].tolist() == flags


def assert_equal_spots(spots, expected, what=""):
    assert spots.dtype == expected.dtype
    for field in expected.dtype.names:
        assert spots[field].tolist() == expected[field].tolist(), f"{what}: {field}"


def spots_array_of_json(spots_json):
    """A .spots.json as a structured array a user could have made: not detect's own dtype."""
    dtype = [("x_px", "f8"), ("y_px", "f8"), ("flux", "f8"), ("peak", "f8"), ("snr", "f8"), ("npix", "i8"), ("flags", "i8")]
    rows = [(s["x_px"], s["y_px"], s["flux"], s["peak"], s["snr"], s["npix"],
             s["saturated"] * 1 | s["blended"] * 2 | s["cluttered"] * 4) for s in spots_json["spots"]]
    return np.array(rows, dtype=dtype)


def grey_frame():
    """A real frame of an 8-bit grey file (uint8 from load_image)."""
    for frame in SOLVABLE:
        if frame_pixels(frame.image)[0].dtype == np.uint8:
            return frame
    raise AssertionError("no 8-bit grey frame among the real frames")


def test_the_real_frames_are_there():
    # 11 frames ship in assets/real-frames, 18 in ../shared: the agreement tests below run on them.
    assert len(FRAMES) >= 11, f"{real_frames_dir()} holds {len(FRAMES)} frames with references"
    assert "cedar_507px" in PRESENT_GROUPS


# ------------------------------------------------------------------ import


def test_import_is_quick_and_does_not_load_numpy():
    code = "import sys, time; t = time.perf_counter(); import starcal; print(time.perf_counter() - t, 'numpy' in sys.modules)"
    seconds, numpy_loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                           check=True).stdout.split()
    # numpy (about 0.2 s to import here) is imported on the first array, not by `import starcal`.
    assert numpy_loaded == "False"
    # The target is 100 ms; the bound leaves room for a loaded machine.
    assert float(seconds) < 0.3


def test_module_documents_itself():
    assert "starcal" in starcal.__doc__
    for function in (starcal.load_image, starcal.detect, starcal.identify, starcal.solve, starcal.calibrate, starcal.render,
                     starcal.Camera.from_fov, starcal.Camera.from_focal, starcal.Camera.load):
        assert function.__doc__ and len(function.__doc__) > 80, function.__name__
    assert re.fullmatch(r"\d+\.\d+\.\d+", starcal.__version__)


# ------------------------------------------------------------------ Camera


def test_camera_from_fov_is_the_cli_fov_camera():
    camera = starcal.Camera.from_fov(507, 507, 10.2)
    # sensorFromFieldOfView: a 5 um pitch, the focal length that gives the field across the width.
    assert camera.pitch_mm == 0.005
    assert camera.focal_mm == pytest.approx(0.5 * 507 * 0.005 / math.tan(math.radians(5.1)), rel=1e-14)
    assert camera.focal_px == pytest.approx(camera.focal_mm / 0.005, rel=1e-15)
    assert (camera.width_px, camera.height_px) == (507, 507)
    assert camera.fov_deg[0] == pytest.approx(10.2, rel=1e-12)
    # Pixel (0, 0) is the centre of the top-left pixel: the detector centre is ((w-1)/2, (h-1)/2).
    assert camera.principal_point_px == (253.0, 253.0)
    assert camera.principal_point_mm == (0.0, 0.0)
    assert camera.distortion == (0.0, 0.0, 0.0)
    assert not camera.has_detector
    assert "507x507" in repr(camera)


def test_camera_from_focal_keeps_focal_and_pitch():
    camera = starcal.Camera.from_focal(1280, 960, 33.5, 0.005)
    assert (camera.focal_mm, camera.pitch_mm, camera.focal_px) == (33.5, 0.005, 33.5 / 0.005)
    assert camera.principal_point_px == (639.5, 479.5)


def test_camera_load_reads_a_sensor_file_with_its_detector():
    camera = starcal.Camera.load(HE2016)  # a pathlib.Path, as any os.PathLike
    assert (camera.name, camera.width_px, camera.focal_mm, camera.pitch_mm) == ("he2016", 1024, 43.56, 0.015)
    assert camera.has_detector


def test_camera_to_json_is_a_sensor_file_that_loads_back(tmp_path):
    camera = starcal.Camera.from_fov(512, 512, 10.13)
    path = tmp_path / "camera.json"
    path.write_text(camera.to_json())
    again = starcal.Camera.load(str(path))
    assert (again.focal_mm, again.pitch_mm, again.width_px, again.height_px) == (
        camera.focal_mm, camera.pitch_mm, camera.width_px, camera.height_px)


def test_camera_to_opencv_is_the_pinhole_matrix_and_the_radial_coefficients():
    camera = starcal.Camera.load(HE2016)
    matrix, distortion = camera.to_opencv()
    assert matrix.shape == (3, 3) and matrix.dtype == np.float64
    f = 43.56 / 0.015
    assert matrix.tolist() == [[f, 0.0, 511.5], [0.0, f, 511.5], [0.0, 0.0, 1.0]]
    assert distortion.shape == (5,) and distortion.tolist() == [0.0] * 5  # the nominal camera has none


LENSES = {
    "radial": ({"q1": 5e-4}, 1),
    "brown_conrady": ({"distortion": {"model": "brown_conrady", "k1": 0.987, "p1": 5e-4, "p2": -3e-4}}, 1),
    "rational_thin_prism": ({"distortion": {"model": "brown_conrady", "k1": 0.9, "k2": 0.2, "k4": 0.05, "p1": 5e-4,
                                            "s1": 2e-4, "s4": -1e-4}}, 1),
    "mirror_image": ({"distortion": {"model": "brown_conrady", "k1": 0.987, "p1": 5e-4, "p2": -3e-4}}, -1),
}


@pytest.mark.parametrize("lens", sorted(LENSES))
def test_opencv_projects_the_rendered_stars_where_starcal_put_them(lens, tmp_path):
    cv2 = pytest.importorskip("cv2", reason="python3-opencv is not installed")
    sensor = json.loads(HE2016.read_text())
    fields, parity = LENSES[lens]
    # The true camera as the nominal one too, so that the Camera's export is the camera rendered through.
    camera = {k: v for k, v in sensor["true_camera"].items() if k not in ("q1", "q2", "q3")}
    camera.update(fields, parity=parity)
    sensor["nominal_camera"] = sensor["true_camera"] = camera
    path = tmp_path / "lens.json"
    path.write_text(json.dumps(sensor))
    camera = starcal.Camera.load(path)
    assert camera.parity == parity
    assert camera.distortion_model == ("radial" if lens == "radial" else "brown_conrady")
    matrix, distortion = camera.to_opencv()
    _, truth = starcal.render(camera, 83.8, -5.4, 30.0, seed=3)
    stars = [s for s in truth["stars"] if s["on_detector"]]
    assert len(stars) > 20
    ideal = np.array([[s["x_ideal_px"], s["y_ideal_px"]] for s in stars])
    # OpenCV's normalised coordinates of each star's undistorted pinhole image (fx < 0 for a mirror).
    normalised = np.column_stack([(ideal[:, 0] - matrix[0, 2]) / matrix[0, 0], (ideal[:, 1] - matrix[1, 2]) / matrix[1, 1],
                                  np.ones(len(stars))])
    projected, _ = cv2.projectPoints(normalised, np.zeros(3), np.zeros(3), matrix, distortion)
    truth_px = np.array([[s["x_px"], s["y_px"]] for s in stars])
    assert np.abs(projected.reshape(-1, 2) - truth_px).max() <= 1e-3


def test_opencv_fisheye_projects_the_rendered_stars_of_an_all_sky_camera_where_starcal_put_them():
    cv2 = pytest.importorskip("cv2", reason="python3-opencv is not installed")
    lens = {"model": "fisheye", "k1": 0.02, "k2": -0.003, "k3": 4e-4, "k4": -2e-5}
    camera = starcal.Camera.from_focal(1024, 1024, 1024 * 0.015 / math.pi, 0.015, distortion=lens)  # 180 deg across
    assert camera.distortion_model == "fisheye"
    assert camera.fov_deg[0] == pytest.approx(180.0)
    matrix, distortion = camera.to_opencv()
    assert distortion.tolist() == [0.02, -0.003, 4e-4, -2e-5]
    _, truth = starcal.render(camera, 83.8, -5.4, 30.0, seed=3)
    f_px = matrix[1, 1]
    ideal = np.array([[s["x_ideal_px"] - matrix[0, 2], s["y_ideal_px"] - matrix[1, 2]] for s in truth["stars"] if s["on_detector"]])
    theta = np.hypot(ideal[:, 0], ideal[:, 1]) / f_px  # the equidistant ideal image: f theta from the principal point
    inside = theta < math.radians(88.0)  # cv2.fisheye takes theta from X/Z: up to 90 deg only
    assert inside.sum() > 500 and (~inside).sum() > 100  # stars beyond 90 deg are rendered too
    azimuth = np.arctan2(ideal[inside, 1], ideal[inside, 0])
    directions = np.column_stack([np.tan(theta[inside]) * np.cos(azimuth), np.tan(theta[inside]) * np.sin(azimuth),
                                  np.ones(inside.sum())]).reshape(-1, 1, 3)
    projected, _ = cv2.fisheye.projectPoints(directions, np.zeros(3), np.zeros(3), matrix, distortion)
    truth_px = np.array([[s["x_px"], s["y_px"]] for s in truth["stars"] if s["on_detector"]])[inside]
    assert np.abs(projected.reshape(-1, 2) - truth_px).max() <= 1e-3
    with pytest.raises(ValueError) as error:
        starcal.Camera.from_fov(1024, 1024, 120.0, distortion={"model": "fisheye"})
    assert "a fisheye is given by its focal length" in str(error.value)


def test_a_camera_is_given_a_lens_and_a_parity_as_the_camera_json_gives_them():
    lens = {"model": "brown_conrady", "k1": 0.2, "p1": 1e-4, "p2": -2e-4}
    camera = starcal.Camera.from_focal(1024, 1024, 20.0, 0.01, distortion=lens, parity=-1)
    matrix, distortion = camera.to_opencv()
    assert matrix[0, 0] == pytest.approx(-2000.0) and matrix[1, 1] == pytest.approx(2000.0)
    assert distortion.tolist() == [0.2, 0.0, 1e-4, -2e-4, 0.0]
    with pytest.raises(ValueError) as error:
        starcal.Camera.from_fov(1024, 1024, 20.0, distortion={"model": "brown_conrady", "q1": 1e-4})
    assert "is not a term of the brown_conrady model" in str(error.value)
    with pytest.raises(ValueError) as error:
        starcal.Camera.from_fov(1024, 1024, 20.0, parity=0)
    assert "parity: must be 1 or -1" in str(error.value)


@pytest.mark.parametrize("make, message", [
    (lambda: starcal.Camera.from_fov(507, 507, float("nan")), "field of view nan deg must lie in (0, 170]"),
    (lambda: starcal.Camera.from_fov(507, 507, 175.0), "must lie in (0, 170]"),
    (lambda: starcal.Camera.from_focal(507, 507, float("nan"), 0.005), "field 'nominal_camera.focal_mm' must be positive"),
    (lambda: starcal.Camera.from_focal(507, 507, 14.2, 2.0), "field 'nominal_camera.pitch_mm' must be in (0, 1] mm"),
    (lambda: starcal.Camera.from_focal(0, 507, 14.2, 0.005), "field 'nominal_camera.width_px' must be in [1, 50000]"),
    (lambda: starcal.Camera.load("/nonexistent/sensor.json"), "/nonexistent/sensor.json"),
])
def test_an_impossible_camera_is_a_value_error_with_the_cli_message(make, message):
    with pytest.raises(ValueError) as error:
        make()
    assert message in str(error.value)


def test_a_camera_has_no_public_constructor():
    with pytest.raises(TypeError):
        starcal.Camera()


# ------------------------------------------------------------------ load_image


def test_load_image_gives_a_grey_file_as_its_counts_and_a_colour_file_as_float_luminance():
    types = {frame_pixels(frame.image)[0].dtype for frame in FRAMES}
    assert types <= {np.dtype(np.uint8), np.dtype(np.float32)}  # every real frame is an 8-bit file
    for frame in FRAMES:
        pixels, _ = frame_pixels(frame.image)
        assert pixels.shape == (frame.height, frame.width)
        assert pixels.flags.c_contiguous
        if pixels.dtype == np.float32:
            assert 0.0 <= float(pixels.min()) and float(pixels.max()) <= 255.0


@pytest.mark.parametrize("path, message", [("/nonexistent/frame.png", "no such file"), ("/", "is a directory, not an image")])
def test_load_image_refuses_what_is_not_an_image(path, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        starcal.load_image(path)


def test_load_image_of_a_corrupt_file_is_a_value_error(tmp_path):
    path = tmp_path / "truncated.jpg"
    path.write_bytes(pathlib.Path(SOLVABLE[0].image).read_bytes()[:600])
    with pytest.raises(ValueError, match="truncated.jpg"):
        starcal.load_image(path)


# ------------------------------------------------------------------ detect


@pytest.mark.parametrize("frame", FRAMES, ids=FRAME_IDS)
def test_detect_gives_the_spots_starcal_detect_writes(frame, cli):
    written = read_json(cli.detect_and_identify(frame, frame.fov_deg).spots)
    pixels, max_value = frame_pixels(frame.image)
    camera = camera_for(frame.width, frame.height, frame.fov_deg)
    assert_same_spots(starcal.detect(pixels, camera, max_value=max_value), written)
    # The same with no camera (a camera of geometry alone assumes nothing about the detector) and
    # from the path, read as the CLI reads it.
    assert_same_spots(starcal.detect(pixels, max_value=max_value), written)
    assert_same_spots(starcal.detect(frame.image), written)


def test_detect_reads_any_layout_of_the_same_pixels_alike():
    frame = grey_frame()
    pixels, _ = frame_pixels(frame.image)
    expected = starcal.detect(pixels)
    assert len(expected) > 20
    # A strided view into a larger array (every second row, every third column), never made contiguous.
    larger = np.zeros((2 * pixels.shape[0], 3 * pixels.shape[1]), dtype=np.uint8)
    larger[::2, ::3] = pixels
    view = larger[::2, ::3]
    assert not view.flags.c_contiguous
    layouts = {
        "strided view": view,
        "Fortran order": np.asfortranarray(pixels),
        "reversed rows and columns": np.ascontiguousarray(pixels[::-1, ::-1])[::-1, ::-1],
        "transposed twice": np.ascontiguousarray(pixels.T).T,
        "read-only, in a bytes buffer": np.frombuffer(pixels.tobytes(), dtype=np.uint8).reshape(pixels.shape),
    }
    for layout, array in layouts.items():
        assert np.array_equal(array, pixels)
        assert_equal_spots(starcal.detect(array), expected, layout)


def test_detect_takes_uint8_uint16_and_float32_counts_alike():
    frame = grey_frame()
    pixels, _ = frame_pixels(frame.image)
    as_uint8 = starcal.detect(pixels)
    # The same counts in 16 bits, told the 8-bit type's top, are the same frame to detection.
    assert_equal_spots(starcal.detect(pixels.astype(np.uint16), max_value=255), as_uint8, "uint16")
    # As float they take the float path, which gives exactly the spots of the counts' path.
    as_float = starcal.detect(pixels.astype(np.float32), max_value=255)
    for field in ("x_px", "y_px", "flux", "npix"):
        assert as_float[field].tolist() == as_uint8[field].tolist(), field
    # A 16-bit frame's own top is 65535: detection runs, on the same stars.
    assert abs(len(starcal.detect(pixels.astype(np.uint16))) - len(as_uint8)) <= len(as_uint8) // 10


def test_detect_returns_a_structured_array_of_spots_brightest_first():
    pixels = frame_pixels(grey_frame().image)[0]
    spots = starcal.detect(pixels)
    assert spots.dtype.names == ("x_px", "y_px", "flux", "peak", "snr", "npix", "flags")
    assert spots.ndim == 1 and len(spots) > 20
    assert np.all(np.diff(spots["flux"]) <= 0)
    # Pixel (0, 0) is the centre of the top-left pixel: every centroid lies within half a pixel of the grid.
    height, width = pixels.shape
    assert np.all((spots["x_px"] >= -0.5) & (spots["x_px"] <= width - 0.5))
    assert np.all((spots["y_px"] >= -0.5) & (spots["y_px"] <= height - 0.5))
    assert set(np.unique(spots["flags"]).tolist()) <= set(range(8))


def test_detect_threshold_and_method_are_the_cli_options():
    pixels = frame_pixels(grey_frame().image)[0]
    assert len(starcal.detect(pixels, threshold_sigma=20.0)) < len(starcal.detect(pixels))
    cog = starcal.detect(pixels, method="cog")
    assert len(cog) > 0 and cog["x_px"].tolist() != starcal.detect(pixels)["x_px"].tolist()


@pytest.mark.parametrize("image, message", [
    (np.zeros((0, 5), dtype=np.uint8), "image array: image has no pixels (shape (0, 5))"),
    (np.zeros((8, 8, 3), dtype=np.uint8), "image array: has 3 dimensions (shape (8, 8, 3))"),
    (np.zeros(64, dtype=np.uint16), "has 1 dimensions"),
    (np.zeros((8, 8), dtype=np.float64), "dtype float64 is not read; give uint8, uint16 or float32"),
    (np.zeros((8, 8), dtype=">u2"), "dtype >u2 is not read"),
    (np.full((8, 8), np.nan, dtype=np.float32), "image array: image holds NaN or infinite pixel values"),
])
def test_detect_refuses_an_array_that_is_no_frame(image, message):
    with pytest.raises(ValueError) as error:
        starcal.detect(image)
    assert message in str(error.value)


def test_detect_refusals_name_the_image_and_the_option():
    pixels = frame_pixels(grey_frame().image)[0]
    with pytest.raises(ValueError, match=r"^night\.jpg: image is \d+x\d+ but the camera is 100x100$"):
        starcal.detect(pixels, starcal.Camera.from_fov(100, 100, 10.0), name="night.jpg")
    with pytest.raises(ValueError, match=re.escape("unknown centroid method 'best' (use cog, iwcog or gauss)")):
        starcal.detect(pixels, method="best")
    with pytest.raises(ValueError, match="threshold_sigma: 1 must lie in"):
        starcal.detect(pixels, threshold_sigma=1.0)
    with pytest.raises(ValueError, match="max_value: -1 must be a finite number"):
        starcal.detect(pixels, max_value=-1.0)
    with pytest.raises(ValueError, match="pass max_value only with an array"):
        starcal.detect(grey_frame().image, max_value=255.0)
    with pytest.raises(TypeError):
        starcal.detect([[1, 2], [3, 4]])


def one_pixel_png():
    """A valid 1x1 8-bit grey PNG, written by hand (no imaging module needed)."""
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    header = struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\x00\x00")) + chunk(b"IEND", b"")


def test_a_thumbnail_given_by_its_path_is_refused_by_name_as_the_commands_refuse_it(tmp_path):
    thumbnail = tmp_path / "0_thumb.png"
    thumbnail.write_bytes(one_pixel_png())
    for call in (lambda: starcal.detect(thumbnail), lambda: starcal.solve(thumbnail, starcal.Camera.from_fov(1, 1, 10.0))):
        with pytest.raises(ValueError, match=re.escape("0_thumb.png: image of 1x1 pixels is too small to hold stars")):
            call()


# ------------------------------------------------------------------ identify and solve


@pytest.mark.parametrize("frame", FRAMES, ids=FRAME_IDS)
def test_solve_gives_the_identification_and_wcs_starcal_identify_writes(frame, cli):
    written = cli.detect_and_identify(frame, frame.fov_deg)
    solution = solve_frame(frame)
    identification = read_json(written.identification)
    assert without_spots_file(json.loads(solution.to_json())) == without_spots_file(identification)
    assert_same_spots(solution.spots, read_json(written.spots))
    assert solution.solved == frame.reference_solved == (identification["status"] == "solved")
    if solution.solved:
        # The image centre to the bit (the issue asks 1e-9 deg).
        assert (solution.centre_ra_deg, solution.centre_dec_deg) == (identification["centre_ra_deg"], identification["centre_dec_deg"])
        wcs_file = written.wcs.read_text()  # the header padded to whole 2880-byte FITS blocks
        assert len(wcs_file) % 2880 == 0
        assert wcs_file.startswith(solution.wcs_header)
        assert wcs_file[len(solution.wcs_header):].strip(" ") == ""
    else:
        assert not written.wcs.exists() and solution.wcs_header is None


@pytest.mark.parametrize("frame", FRAMES, ids=FRAME_IDS)
def test_identify_of_the_cli_spots_is_the_cli_identification(frame, cli):
    written = cli.detect_and_identify(frame, frame.fov_deg)
    spots = spots_array_of_json(read_json(written.spots))
    solution = starcal.identify(spots, camera_for(frame.width, frame.height, frame.fov_deg), name=frame.image)
    assert without_spots_file(json.loads(solution.to_json())) == without_spots_file(read_json(written.identification))


def test_search_fov_finds_the_camera_identify_with_a_field_range_finds(cli):
    """starcal.search_fov(image, (MIN, MAX)) is `identify --fov-deg MIN:MAX`: the same camera, to the
    bit, and solving with it gives that command's identification."""
    frame = SOLVABLE[0]
    out = cli.folder / f"{frame.stem}-searched"
    cli.run("detect", frame.image, "--quiet", "--out", out)
    cli.run("identify", out / f"{frame.stem}.spots.json", "--fov-deg", "5:30", "--quiet", "--out", out)
    written = read_json(out / f"{frame.stem}.id.json")
    pixels, max_value = frame_pixels(frame.image)
    camera = starcal.search_fov(pixels, (5, 30), max_value=max_value)
    assert camera.focal_mm == written["nominal_camera"]["focal_mm"]
    assert abs(camera.fov_deg[0] - frame.fov_deg) < 0.04 * frame.fov_deg  # the guess is the reference's, 3 % off
    solution = starcal.solve(pixels, camera, max_value=max_value, name=frame.image)
    assert without_spots_file(json.loads(solution.to_json())) == without_spots_file(written)


def test_search_fov_refuses_a_bad_range_and_says_when_no_field_identifies_the_frame():
    frame = SOLVABLE[0]
    pixels, max_value = frame_pixels(frame.image)
    with pytest.raises(ValueError, match="0.5 <= MIN < MAX <= 170"):
        starcal.search_fov(pixels, (30, 5), max_value=max_value)
    blank = np.zeros((frame.height, frame.width), dtype=np.uint16)
    with pytest.raises(starcal.NoSolutionError, match="no field of view in 5:30 identifies it"):
        starcal.search_fov(blank, (5, 30))


def test_a_field_search_made_once_gives_each_frame_the_camera_search_fov_gives():
    """starcal.FieldSearch keeps its databases across frames; each frame's camera is the one
    search_fov (and run --from-images with no camera: 1 to 60 deg) finds for it."""
    search = starcal.FieldSearch((1, 60))
    for frame in SOLVABLE[:3]:
        pixels, max_value = frame_pixels(frame.image)
        camera = search.camera(pixels, max_value=max_value)
        assert camera.focal_mm == starcal.search_fov(pixels, max_value=max_value).focal_mm
        assert abs(camera.fov_deg[0] - frame.fov_deg) < 0.04 * frame.fov_deg, frame.image
    with pytest.raises(ValueError, match="narrower than identification supports"):
        starcal.FieldSearch((0.5, 0.8))


def test_identify_of_detected_spots_is_solve():
    frame = SOLVABLE[0]
    pixels, max_value = frame_pixels(frame.image)
    camera = camera_for(frame.width, frame.height, frame.fov_deg)
    identified = starcal.identify(starcal.detect(pixels, camera, max_value=max_value), camera, name="x")
    assert identified.to_json() == starcal.solve(pixels, camera, max_value=max_value, name="x").to_json()


def test_a_solution_says_where_the_frame_looks_and_which_stars_it_holds(cli):
    frame = frame_named("cedar_orion2") if "cedar_orion2" in FRAME_IDS else SOLVABLE[0]
    solution = solve_frame(frame)
    written = read_json(cli.detect_and_identify(frame, frame.fov_deg).identification)
    assert solution.solved and solution.reason == "" and solution.failure == "none"
    assert (solution.width_px, solution.height_px, solution.image) == (frame.width, frame.height, frame.image)
    assert solution.roll_deg == written["attitude"]["roll_deg"]
    assert (solution.boresight_ra_deg, solution.boresight_dec_deg) == (written["attitude"]["ra_deg"], written["attitude"]["dec_deg"])
    for name in ("pixel_scale_arcsec", "false_match_probability", "residual_rms_px", "predicted_stars", "focal_scale"):
        assert getattr(solution, name) == written[name], name
    assert solution.principal_point_fitted == (written["principal_point"] == "fitted")
    assert solution.false_match_probability < 1e-9
    # Matches: the .id.json's, with each star's catalog position and its residual.
    matches = solution.matches
    assert matches.dtype.names == ("spot", "catalog", "catalog_id", "x_px", "y_px", "ra_deg", "dec_deg", "residual_px")
    assert [(int(m["spot"]), m["catalog"].decode(), int(m["catalog_id"]), float(m["x_px"]), float(m["y_px"]))
            for m in matches] == [
        (m["spot"], m.get("catalog", "HR"), m["catalog_id"], m["x_px"], m["y_px"]) for m in written["matches"]]
    # Each residual is the identifier's own: their RMS is the identification's residual.
    assert np.sqrt(np.mean(matches["residual_px"] ** 2)) == pytest.approx(solution.residual_rms_px, rel=1e-6)
    # Every matched star lies within the field around the centre.
    half_diagonal_deg = 0.5 * math.hypot(frame.width, frame.height) * solution.pixel_scale_arcsec / 3600
    for star in matches:
        assert angular_separation_deg(star["ra_deg"], star["dec_deg"], solution.centre_ra_deg,
                                      solution.centre_dec_deg) < 1.1 * half_diagonal_deg
    # The cameras: the fitted one and the one told.
    estimate = solution.camera_estimate
    assert estimate.focal_mm == written["camera_estimate"]["focal_mm"]
    assert estimate.distortion[0] == written["camera_estimate"]["q1"]
    assert solution.nominal_camera.focal_mm == written["nominal_camera"]["focal_mm"]
    assert solution.identify_ms > 0.0
    assert "solved" in repr(solution)


def test_an_unidentified_frame_says_why_and_has_no_sky_values():
    camera = starcal.Camera.from_fov(507, 507, 10.2)
    no_spots = np.zeros(0, dtype=[("x_px", "f8"), ("y_px", "f8")])
    solution = starcal.identify(no_spots, camera)
    assert not solution.solved
    assert solution.failure == "too_few_spots" and solution.reason
    for name in ("centre_ra_deg", "centre_dec_deg", "roll_deg", "pixel_scale_arcsec", "false_match_probability",
                 "wcs_header", "camera_estimate"):
        assert getattr(solution, name) is None, name
    assert len(solution.matches) == 0
    written = json.loads(solution.to_json())
    assert written["status"] == "failed" and written["failure"] == "too_few_spots"


def test_identify_takes_a_structured_array_with_positions_alone():
    frame = SOLVABLE[0]
    spots = starcal.detect(*frame_pixels(frame.image)[:1])
    positions = np.zeros(len(spots), dtype=[("y_px", "f4"), ("x_px", "f4")])  # other types, other order
    positions["x_px"], positions["y_px"] = spots["x_px"], spots["y_px"]
    solution = starcal.identify(positions, camera_for(frame.width, frame.height, frame.fov_deg))
    assert isinstance(solution, starcal.Solution) and solution.width_px == frame.width
    assert len(solution.spots) == len(spots) and solution.spots["flux"].tolist() == [0.0] * len(spots)


def test_identify_refuses_spots_that_are_not_spots_of_the_camera():
    camera = starcal.Camera.from_fov(507, 507, 10.2)
    outside = np.array([(600.0, 20.0)], dtype=[("x_px", "f8"), ("y_px", "f8")])
    with pytest.raises(ValueError, match=re.escape("spots[0]: x_px (with y_px) lies outside the 507x507 image")):
        starcal.identify(outside, camera)
    with pytest.raises(ValueError, match="spots: a structured array with fields x_px and y_px"):
        starcal.identify(np.zeros((5, 2)), camera)
    with pytest.raises(ValueError, match=re.escape("spots[0]: x_px must be finite")):
        starcal.identify(np.array([(np.nan, 1.0)], dtype=[("x_px", "f8"), ("y_px", "f8")]), camera)
    with pytest.raises(ValueError, match=re.escape("tolerance: 0.5 must lie in [0.01, 0.4]")):
        starcal.identify(outside[:0], camera, tolerance=0.5)


def test_solve_refuses_a_frame_of_another_size():
    frame = SOLVABLE[0]
    with pytest.raises(ValueError, match=re.escape(f"{frame.image}: image is {frame.width}x{frame.height} but the camera is 100x100")):
        starcal.solve(frame.image, starcal.Camera.from_fov(100, 100, 10.0))


def test_the_pattern_database_is_cached_where_the_cli_caches_it():
    solve_frame(SOLVABLE[0])
    cached = list(pathlib.Path(os.environ["STARCAL_CACHE_DIR"]).glob("patterns-v6-*.bin"))
    assert cached, "no pattern database in $STARCAL_CACHE_DIR"


# ------------------------------------------------------------------ the WCS header


def header_cards(header):
    """The value cards of a FITS header of 80-character cards ending in END: {key: value}."""
    assert len(header) % 80 == 0 and header.isascii()
    cards = [header[i:i + 80] for i in range(0, len(header), 80)]
    assert cards[-1].rstrip() == "END"
    values = {}
    for card in cards[:-1]:
        assert card[8:10] == "= ", card
        value = card[10:].split(" / ")[0].strip()
        values[card[:8].strip()] = value.strip("'").strip() if value.startswith("'") else value
    return values


def sip(values, name, u, v):
    return sum(float(value) * u ** int(match.group(1)) * v ** int(match.group(2))
               for key, value in values.items() if (match := re.fullmatch(name + r"_(\d+)_(\d+)", key)))


def sky_of_pixel(values, x, y):
    """TAN-SIP from first principles: starcal pixel (0-based) -> RA, Dec (deg)."""
    u = x + 1.0 - float(values["CRPIX1"])
    v = y + 1.0 - float(values["CRPIX2"])
    u, v = u + sip(values, "A", u, v), v + sip(values, "B", u, v)
    xi = math.radians(float(values["CD1_1"]) * u + float(values["CD1_2"]) * v)
    eta = math.radians(float(values["CD2_1"]) * u + float(values["CD2_2"]) * v)
    ra0, dec0 = math.radians(float(values["CRVAL1"])), math.radians(float(values["CRVAL2"]))
    across = math.cos(dec0) - eta * math.sin(dec0)
    ra = ra0 + math.atan2(xi, across)
    dec = math.atan2(eta * math.cos(dec0) + math.sin(dec0), math.hypot(xi, across))
    return math.degrees(ra) % 360.0, math.degrees(dec)


def angular_separation_deg(ra1, dec1, ra2, dec2):
    ra1, dec1, ra2, dec2 = map(math.radians, (ra1, dec1, ra2, dec2))
    cosine = math.sin(dec1) * math.sin(dec2) + math.cos(dec1) * math.cos(dec2) * math.cos(ra1 - ra2)
    return math.degrees(math.acos(max(-1.0, min(1.0, cosine))))


def test_the_wcs_header_is_a_tan_sip_header_that_puts_each_matched_spot_on_its_star():
    frame = frame_named("cedar_orion2") if "cedar_orion2" in FRAME_IDS else SOLVABLE[0]
    solution = solve_frame(frame)
    values = header_cards(solution.wcs_header)
    assert (values["CTYPE1"], values["CTYPE2"]) == ("RA---TAN-SIP", "DEC--TAN-SIP")  # a fitted q1: SIP terms
    assert (values["CUNIT1"], values["RADESYS"], values["NAXIS"]) == ("deg", "FK5", "0")
    assert (int(values["IMAGEW"]), int(values["IMAGEH"])) == (frame.width, frame.height)
    # The projection's centre is the boresight, through the principal point (FITS pixels are 1-based).
    assert float(values["CRVAL1"]) == pytest.approx(solution.boresight_ra_deg, abs=1e-12)
    assert float(values["CRVAL2"]) == pytest.approx(solution.boresight_dec_deg, abs=1e-12)
    principal_x, principal_y = solution.camera_estimate.principal_point_px
    assert (float(values["CRPIX1"]), float(values["CRPIX2"])) == pytest.approx((principal_x + 1, principal_y + 1), abs=1e-12)
    centre = sky_of_pixel(values, (frame.width - 1) / 2, (frame.height - 1) / 2)
    assert angular_separation_deg(*centre, solution.centre_ra_deg, solution.centre_dec_deg) * 3600 < 0.01
    # Each matched spot lands where its catalog star is, as far off as its own residual says.
    for star in solution.matches:
        off_px = angular_separation_deg(*sky_of_pixel(values, star["x_px"], star["y_px"]), star["ra_deg"],
                                        star["dec_deg"]) * 3600 / solution.pixel_scale_arcsec
        assert off_px <= 1.1 * star["residual_px"] + 0.02, int(star["catalog_id"])


def test_astropy_reads_the_wcs_header():
    fits = pytest.importorskip("astropy.io.fits", reason="astropy is not installed (Debian python3-astropy)")
    wcs = pytest.importorskip("astropy.wcs", reason="astropy is not installed (Debian python3-astropy)")
    frame = SOLVABLE[0]
    solution = solve_frame(frame)
    world = wcs.WCS(fits.Header.fromstring(solution.wcs_header))
    matches = solution.matches
    ra, dec = world.all_pix2world(matches["x_px"], matches["y_px"], 0)  # origin 0: starcal's pixels
    for k, star in enumerate(matches):
        off_px = angular_separation_deg(ra[k], dec[k], star["ra_deg"], star["dec_deg"]) * 3600 / solution.pixel_scale_arcsec
        assert off_px <= 1.1 * star["residual_px"] + 0.02


# ------------------------------------------------------------------ calibrate


def group_frames(group):
    stems, fov_deg = GROUPS[group]
    frames = [frame_named(stem) for stem in stems]
    return frames, (fov_deg if fov_deg is not None else frames[0].fov_deg)


def solve_group(group, name_of=lambda frame: frame.image):
    frames, fov_deg = group_frames(group)
    camera = camera_for(frames[0].width, frames[0].height, fov_deg)
    return [solve_frame(frame, camera, name=name_of(frame)) for frame in frames]


@pytest.mark.parametrize("group", PRESENT_GROUPS)
def test_calibrate_gives_the_calibration_starcal_calibrate_writes(group, cli, tmp_path):
    frames, fov_deg = group_frames(group)
    identifications = [cli.detect_and_identify(frame, fov_deg).identification for frame in frames]
    out = tmp_path / "calibration.json"
    cli.run("calibrate", *identifications, "--out", out)
    calibration = starcal.calibrate(solve_group(group))
    assert calibration.to_json() == out.read_text()  # the same text, byte for byte
    # The OpenCV camera of the YAML written beside it.
    yaml = (tmp_path / "calibration.yaml").read_text()
    written_matrix = [float(x) for x in re.search(r"camera_matrix:.*?data: \[(.*?)\]", yaml, re.S).group(1).split(",")]
    matrix, distortion = calibration.to_opencv()
    assert matrix.flatten().tolist() == pytest.approx(written_matrix, rel=1e-15)
    assert distortion[0] == pytest.approx(calibration.distortion[0] * calibration.focal_mm ** 2, rel=1e-15)


@pytest.mark.parametrize("options, flags", [
    ({"model": "paper"}, ["--model", "paper"]),
    ({"hold": "q1"}, ["--hold", "q1"]),
    ({"hold": ["cx", "cy"], "free": ["q1"]}, ["--hold", "cx,cy", "--free", "q1"]),
    ({"selection": "case3", "model": "paper", "epsilon_mm": 0.02}, ["--model", "paper", "--select", "case3", "--epsilon", "0.02"]),
    ({"distortion_terms": 2, "free": "cx,cy"}, ["--distortion-terms", "2", "--free", "cx,cy"]),
], ids=["paper", "hold-q1", "hold-and-free", "paper-case3", "two-terms"])
def test_calibrate_options_are_the_cli_options(options, flags, cli, tmp_path):
    frames, fov_deg = group_frames("cedar_507px")
    identifications = [cli.detect_and_identify(frame, fov_deg).identification for frame in frames]
    out = tmp_path / "calibration.json"
    completed = cli.run("calibrate", *identifications, *flags, "--out", out, ok=(0, 4))
    try:
        ours = starcal.calibrate(solve_group("cedar_507px"), **options).to_json()
    except starcal.NoSolutionError:
        ours = None
    # Both determine it, identically, or neither does (exit 4).
    assert ours == (out.read_text() if completed.returncode == 0 else None)


def test_calibrate_gives_what_run_from_images_gives(cli, tmp_path):
    # The README's worked example: four frames of the shipped camera, --fov-deg 10.2.
    frames, fov_deg = group_frames("cedar_507px")
    images = tmp_path / "cedar-frames"
    images.mkdir()
    for frame in frames:
        (images / pathlib.Path(frame.image).name).symlink_to(frame.image)
    out = tmp_path / "cedar-out"
    cli.run("run", "--from-images", images, "--fov-deg", exact(fov_deg), "--quiet", "--out", out)
    # run records each frame by its file name.
    solutions = solve_group("cedar_507px", name_of=lambda frame: pathlib.Path(frame.image).name)
    for frame, solution in zip(frames, solutions):
        assert without_spots_file(json.loads(solution.to_json())) == without_spots_file(read_json(out / f"{frame.stem}.id.json"))
    written = read_json(out / "calibration_joint_all.json")
    assert written.pop("recommended") is True
    assert json.loads(starcal.calibrate(solutions).to_json()) == written


def test_a_calibration_holds_the_camera_its_errors_and_its_quality():
    solutions = solve_group("cedar_507px")
    calibration = starcal.calibrate(solutions, model="joint")
    written = json.loads(calibration.to_json())
    assert (calibration.model, calibration.selection) == ("joint", "all")
    assert calibration.focal_mm == written["camera"]["focal_mm"]
    assert calibration.focal_px == pytest.approx(calibration.focal_mm / 0.005, rel=1e-15)
    # The README's result: f = 2851.6 px (astrometry.net: 2838.8-2855.6 px frame by frame).
    assert 2838.0 < calibration.focal_px < 2857.0
    assert calibration.principal_point_mm == (written["camera"]["cx_mm"], written["camera"]["cy_mm"])
    assert calibration.principal_point_px == pytest.approx(
        (253.0 + written["camera"]["cx_mm"] / 0.005, 253.0 + written["camera"]["cy_mm"] / 0.005), abs=1e-9)
    assert calibration.distortion == (written["camera"]["q1"], written["camera"]["q2"], written["camera"]["q3"])
    assert calibration.parameters == written["parameter_order"]
    assert calibration.values == {name: entry["value"] for name, entry in written["parameters"].items()}
    assert calibration.standard_errors == {name: entry["standard_error"] for name, entry in written["parameters"].items()}
    correlations = calibration.correlations
    assert correlations.shape == (len(calibration.parameters),) * 2
    assert correlations.tolist() == written["correlations"]
    assert np.allclose(np.diag(correlations), 1.0)
    quality = calibration.quality
    assert quality == written["quality"]
    assert quality["verdict"] in ("good", "weak") and isinstance(quality["warnings"], list)
    # The principal point is held at the centre, as the README says (its standard error would be 14 px).
    assert "cx_mm" in quality["held"] and "cx_mm" not in calibration.parameters
    assert (calibration.frames, calibration.stars, calibration.pairs) == (written["frames"], written["stars"], written["pairs"])
    assert calibration.residual_rms_after_arcsec == written["residual_rms_after_arcsec"]
    assert calibration.camera.focal_mm == calibration.focal_mm
    assert calibration.to_opencv()[0][0, 0] == pytest.approx(calibration.focal_px, rel=1e-15)
    assert "joint/all" in repr(calibration)
    # Known by its field of view alone: no pitch, so pixels and OpenCV's k1 (= q1 f^2) speak for it.
    assert calibration.pitch_known is False
    q1 = written["camera"]["q1"]
    assert calibration.distortion_k[0] == pytest.approx(q1 * calibration.focal_mm ** 2, rel=1e-12)
    assert calibration.distortion_k[0] == pytest.approx(written["camera_px"]["k1"], rel=1e-15)
    assert f"f {calibration.focal_px:.1f} px" in repr(calibration) and " mm" not in repr(calibration)


def test_a_decentred_lens_is_calibrated_as_brown_conrady_and_the_data_say_so(tmp_path):
    sensor = json.loads(HE2016.read_text())
    true = {k: v for k, v in sensor["true_camera"].items() if k not in ("q1", "q2", "q3")}
    true["distortion"] = {"model": "brown_conrady", "k1": 0.987, "p1": 5e-4, "p2": -3e-4}
    sensor["true_camera"] = true
    path = tmp_path / "decentred.json"
    path.write_text(json.dumps(sensor))
    camera = starcal.Camera.load(path)
    solutions = [starcal.solve(starcal.render(camera, 13.0 * k, 80.0 - 4.0 * k, 11.0 * k, seed=k)[0], camera) for k in range(40)]
    named = starcal.calibrate(solutions, model="brown_conrady")
    assert named.distortion_model == "brown_conrady" and named.model_choice is None
    values, errors = named.values, named.standard_errors
    for term, truth in (("p1", 5e-4), ("p2", -3e-4)):
        assert abs(values[term] - truth) < 3.0 * errors[term], term
    assert abs(named.focal_mm - 44.43) < 3.0 * errors["f_mm"]
    chosen = starcal.calibrate(solutions)
    assert chosen.model_choice["chosen"] == "brown_conrady"
    assert chosen.model_choice["wald_statistic"] > chosen.model_choice["threshold"] > 0
    assert [c["model"] for c in chosen.model_choice["candidates"]] == ["radial", "brown_conrady"]
    assert chosen.focal_mm == named.focal_mm  # the data's choice is the fit of that model


def test_calibrate_skips_unsolved_frames_and_raises_no_solution_when_none_is_left():
    camera = starcal.Camera.from_fov(507, 507, 10.2)
    unsolved = starcal.identify(np.zeros(0, dtype=[("x_px", "f8"), ("y_px", "f8")]), camera)
    with pytest.raises(starcal.NoSolutionError) as error:
        starcal.calibrate([unsolved])
    assert isinstance(error.value, RuntimeError)
    assert "no frame was identified in 1 frame(s), so there is nothing to calibrate: solutions[0]: " in str(error.value)
    solutions = solve_group("cedar_507px")
    assert starcal.calibrate(solutions + [unsolved]).to_json() == starcal.calibrate(solutions).to_json()


@pytest.mark.parametrize("arguments, message", [
    ({"solutions": []}, "calibrate: no solutions given"),
    ({"model": "best"}, "unknown calibration model 'best' (use paper, joint, radial, brown_conrady or fisheye)"),
    ({"selection": "case4"}, "unknown star selection 'case4'"),
    ({"hold": ["f"]}, "hold: f cannot be held or freed: it is always fitted"),
    ({"hold": "cx,k9"}, "hold: 'k9' is not a camera parameter (f, cx, cy, q1, q2, q3, k1, k2, k3, k4, k5, k6, p1, p2, s1, s2, s3, s4)"),
    ({"hold": "cx", "free": ["cx"]}, "hold and free name the same parameter"),
    ({"distortion_terms": 4}, "distortion_terms: must be 1, 2 or 3"),
    ({"camera": "other size"}, "solutions[0]: the identification's image is 507x507 but the camera is 512x512"),
])
def test_calibrate_refuses_bad_options_with_the_cli_messages(arguments, message):
    arguments = dict(arguments)
    solutions = arguments.pop("solutions", None)
    if solutions is None:
        solutions = solve_group("cedar_507px")[:1]
    if arguments.get("camera") == "other size":
        arguments["camera"] = starcal.Camera.from_fov(512, 512, 10.2)
    with pytest.raises(ValueError) as error:
        starcal.calibrate(solutions, **arguments)
    assert message in str(error.value)


def test_calibrate_refuses_frames_of_different_cameras_unless_told():
    frame = frame_named("cedar_orion2") if "cedar_orion2" in FRAME_IDS else SOLVABLE[0]
    one = solve_frame(frame, camera_for(frame.width, frame.height, frame.fov_deg))
    other = solve_frame(frame, camera_for(frame.width, frame.height, frame.fov_deg * 1.01))
    with pytest.raises(ValueError, match=r"solutions\[1\]: identified with another camera than solutions\[0\]"):
        starcal.calibrate([one, other])
    assert starcal.calibrate([one, other], allow_mixed=True).frames == 2


# ------------------------------------------------------------------ render


def test_render_gives_the_frame_and_truth_starcal_render_writes(cli, tmp_path):
    camera = starcal.Camera.load(HE2016)
    image, truth = starcal.render(camera, 10.0, 35.0, 0.0, seed=7)
    cli.run("render", "--sensor", HE2016, "--pointing", "10,35,0", "--frames", "1", "--seed", "7", "--quiet", "--out", tmp_path)
    written = starcal.load_image(tmp_path / "frame_0000.png")
    assert image.dtype == np.uint16 and image.shape == (1024, 1024)
    assert np.array_equal(image, written)
    written_truth = read_json(tmp_path / "frame_0000.truth.json")
    for provenance in ("image", "sensor"):
        del truth[provenance], written_truth[provenance]
    assert truth == written_truth
    # A sensor that describes its detector detects with it, in both.
    cli.run("detect", tmp_path / "frame_0000.png", "--sensor", HE2016, "--quiet", "--out", tmp_path)
    assert_same_spots(starcal.detect(image, camera), read_json(tmp_path / "frame_0000.spots.json"))


def test_a_rendered_frame_is_solved_where_it_was_rendered():
    camera = starcal.Camera.load(HE2016)
    image, truth = starcal.render(camera, 83.8, -5.4, 30.0, seed=3)
    assert len(truth["stars"]) > 20 and truth["attitude"]["ra_deg"] == 83.8
    solution = starcal.solve(image, camera, tolerance=0.10)
    assert solution.solved
    # Where it was rendered, within the 10 px (0.2 deg) the true principal point is off the nominal one.
    assert angular_separation_deg(solution.boresight_ra_deg, solution.boresight_dec_deg, 83.8, -5.4) < 0.5
    assert solution.roll_deg == pytest.approx(30.0, abs=0.5)
    truth_stars = {star["catalog_id"] for star in truth["stars"]}
    assert set(solution.matches["catalog"].tolist()) == {b"HR"}
    assert set(solution.matches["catalog_id"].tolist()) <= truth_stars


def test_render_refuses_an_impossible_pointing():
    camera = starcal.Camera.load(HE2016)
    with pytest.raises(ValueError, match=re.escape("pointing: DEC must lie in [-90, 90]")):
        starcal.render(camera, 10.0, 95.0, 0.0)
    with pytest.raises(ValueError, match="pointing: values must be finite"):
        starcal.render(camera, float("nan"), 0.0, 0.0)


def test_a_fits_frame_is_read_through_the_image_plugin(cli, tmp_path):
    camera = starcal.Camera.load(HE2016)
    image, _ = starcal.render(camera, 10.0, 35.0, 0.0, seed=7)
    cli.run("render", "--sensor", HE2016, "--pointing", "10,35,0", "--frames", "1", "--seed", "7", "--format", "fits",
            "--quiet", "--out", tmp_path)
    fits_file = tmp_path / "frame_0000.fits"
    # FITS frames are written as 32-bit float; the plugin reads them back to the same counts.
    pixels = starcal.load_image(fits_file)
    assert pixels.dtype == np.float32
    assert np.array_equal(pixels, image.astype(np.float32))
    cli.run("detect", fits_file, "--sensor", HE2016, "--quiet", "--out", tmp_path)
    assert_same_spots(starcal.detect(fits_file, camera), read_json(tmp_path / "frame_0000.spots.json"))


# ------------------------------------------------------------------ threads


def test_two_threads_solving_at_once_give_the_answers_of_one_after_another():
    frames = SOLVABLE[:6]
    one_after_another = [solve_frame(frame).to_json() for frame in frames]
    work = frames * 2  # every frame twice, in two threads sharing the cameras
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        at_once = list(pool.map(lambda frame: solve_frame(frame).to_json(), work))
    assert at_once == one_after_another * 2
    solutions = solve_group("cedar_507px")
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        calibrations = list(pool.map(lambda _: starcal.calibrate(solutions).to_json(), range(2)))
    assert calibrations[0] == calibrations[1] == starcal.calibrate(solutions).to_json()


def test_detect_releases_the_gil_so_python_threads_run_meanwhile():
    # A large frame (the grey frame tiled 4 x 4): tens of milliseconds of detection.
    pixels = np.tile(frame_pixels(grey_frame().image)[0], (4, 4))
    ticks, stop = [], threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)  # needs the GIL back each time it wakes

    counter = threading.Thread(target=count)
    counter.start()
    try:
        start = time.perf_counter()
        spots = starcal.detect(pixels)
        end = time.perf_counter()
    finally:
        stop.set()
        counter.join()
    assert len(spots) > 100
    # Had detect held the GIL, the counting thread could not have run at all while it worked.
    middle = [tick for tick in ticks if start + 0.25 * (end - start) < tick < end - 0.25 * (end - start)]
    assert middle, f"no Python thread ran during {1e3 * (end - start):.1f} ms of detect"
