"""Tracking from Python: a frame hinted by the solution of the frame before is identified near it
(Solution.mode "tracking"), as ``identify --attitude-hint`` and ``run --track`` do; a stale hint
is searched lost in space and says so."""
import pathlib

import pytest

import starcal

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def camera():
    return starcal.Camera.load(str(REPOSITORY / "assets" / "sensors" / "he2016.json"))


def test_a_frame_hinted_by_the_frame_before_is_tracked_and_a_stale_hint_is_searched_again(camera):
    first, _ = starcal.render(camera, 120.0, 30.0, 15.0, seed=1)
    second, truth = starcal.render(camera, 120.3, 30.1, 15.2, seed=2)
    before = starcal.solve(first, camera)
    assert before.solved and before.mode is None
    tracked = starcal.solve(second, camera, attitude_hint=before, hint_uncertainty_deg=1.0)
    assert tracked.solved
    assert tracked.mode == "tracking", tracked.mode_note
    assert abs(tracked.boresight_ra_deg - truth["attitude"]["ra_deg"]) < 0.01
    stale = starcal.solve(second, camera, attitude_hint=(140.0, 30.0, 15.0), hint_uncertainty_deg=1.0)
    assert stale.solved and stale.mode == "lost_in_space"
    assert "tracking failed" in stale.mode_note
    with pytest.raises(ValueError, match="hint_uncertainty_deg"):
        starcal.solve(second, camera, attitude_hint=before, hint_uncertainty_deg=90.0)


def test_a_sequence_of_frames_is_tracked_in_order_as_run_track_does(camera):
    # A camera turning 0.2 deg a frame in RA: every frame after the first is tracked.
    frames = [starcal.render(camera, 120.0 + 0.2 * k, 30.0, 15.0, seed=k + 1)[0] for k in range(5)]
    solutions = starcal.track(iter(frames), camera, hint_uncertainty_deg=1.0)
    assert len(solutions) == 5
    assert solutions[0].solved and solutions[0].mode is None
    for k, solution in enumerate(solutions[1:], start=1):
        assert solution.solved and solution.mode == "tracking", solution.mode_note
        assert abs(solution.boresight_ra_deg - (120.0 + 0.2 * k)) < 0.01
    with pytest.raises(ValueError, match="hint_uncertainty_deg"):
        starcal.track(frames, camera, hint_uncertainty_deg=0.0)
