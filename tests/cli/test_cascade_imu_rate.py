"""The study key ``controller.imu_rate_hz`` of a cascade: the gyro's rate the firmware filters
at reaches the cascade's map and its gain table, and a rate that is not a whole multiple of the
rate loop's is one line naming the key."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.design.autopilot.ardupilot_rate_map import rate_map
from recoilctl.design.autopilot.cascade_settings import AP_DEFAULTS
from recoilctl.study import StudyError, load_study
from recoilctl.study.build import build_controller, build_plant
from recoilctl.ocp.plants.trim import operating_point


def _controller(*sets):
    study = load_study(None, ("controller.kind=cascade", "controller.rate_hz=250", *sets))
    model = build_plant(study)
    return build_controller(study, model, operating_point(model))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_key_sets_the_rate_the_gyro_is_filtered_at(autopilot):
    default = _controller(f"controller.autopilot={autopilot}")
    slow = _controller(f"controller.autopilot={autopilot}", "controller.imu_rate_hz=1000")
    assert default.gain_table().extra["imu_rate_hz"] == 2000.0
    assert slow.gain_table().extra["imu_rate_hz"] == 1000.0
    # The held biquad over 4 IMU samples, not 8: another map.
    assert not np.allclose(slow._d["Phi"], default._d["Phi"])
    if autopilot == "ardupilot":
        want = rate_map("pitch", values=dict(AP_DEFAULTS), imu_rate_hz=1000.0, rate_hz=250.0)
        np.testing.assert_allclose(slow._d["Phi"], want.Phi, atol=1e-12)


def test_a_rate_that_is_not_a_whole_multiple_is_one_line_naming_the_key():
    with pytest.raises(StudyError, match="imu_rate_hz: must be a whole multiple of rate_hz"):
        _controller("controller.imu_rate_hz=1100")
