"""Issue 4 acceptance on the full platform: freeway_idm with GNSS noise, through
carma.session.run_session, downtrack error and lane index against ground truth."""

import pytest

from carma.session import run_session

GNSS_SIGMA_KEY = "veh1.drivers.gnss.params.noise.horizontal_sigma_m"


@pytest.mark.parametrize("gnss_sigma_m", [0.5, 1.0])
def test_freeway_downtrack_error_and_lane_index_meet_issue_4(gnss_sigma_m):
    report = run_session("freeway_idm", seed=1, duration_s=30.0,
                         overrides=[f"{GNSS_SIGMA_KEY}={gnss_sigma_m}"])
    veh1 = report["vehicles"]["veh1"]
    assert veh1["downtrack_samples"] > 500
    assert veh1["downtrack_error_rms_m"] < 0.5
    assert veh1["lane_index_correct_fraction"] >= 0.99
