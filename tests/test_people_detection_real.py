"""The classical detector on the real Ouster recordings, where the points could be checked by eye.

Frame 0 of the OS-1 low-data-rate recording has a pedestrian 13 m out at (11.1, -7.2) m in the sensor
frame: in a side view of its points, two legs in stride under a torso, 1.4 m tall, alone on the road.
The same pedestrian is in frames 1 and 2 (legs closer together, 1.36-1.5 m of points, no head return)
and is still missed there (log-odds -2.4 and -0.5: the trees want a head above the shoulders at that
range). The other reports on these recordings were looked at too and are false alarms (a small tree or
sign on a post by a truck, the back and front of parked cars, hedge and bush pieces; see
``bench/detection_real_scans.py --png``), so nothing is pinned there except that the detector runs and
fits the ground.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from skills.navigation.people_detection import ClassicalPeopleDetector

pytest.importorskip("ouster.sdk")
from hardware.ouster import read_frames  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ouster"
OS1_LB = (DATA / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap", DATA / "OS-1-128_v2.3.0_1024x10.json")


@pytest.mark.skipif(not OS1_LB[0].is_file(), reason="shared Ouster recordings not present")
def test_the_pedestrian_on_the_os1_recording_is_reported_standing_where_the_points_show_it() -> None:
    frame = read_frames(*OS1_LB)[0]
    found = ClassicalPeopleDetector().detect(frame)
    near = [d for d in found if math.hypot(d.position[0] - 11.07, d.position[1] + 7.21) < 0.5]
    assert len(near) == 1, [(d.position, d.posture) for d in found]
    assert near[0].posture == "standing" and 12.5 < near[0].range_m < 14.0
