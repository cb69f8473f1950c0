"""When frontier exploration may call the site covered: only after the frontier list has stayed empty over
several scans of a map that stopped growing; an unreachable frontier is skipped only until the next scan."""

from __future__ import annotations

import numpy as np
import pytest

from mission.exploration import FrontierExploration, LatticeExploration
from skills.navigation.planning import OccupancyGrid


class Map:
    """A scripted map: its scans, known area and frontiers, as the perception worker would publish them."""

    def __init__(self) -> None:
        self.scans, self.known_m2, self.frontiers = 0, 0.0, []

    def scan(self, grew_m2: float = 0.0, frontiers: list | None = None) -> None:
        self.scans += 1
        self.known_m2 += grew_m2
        self.frontiers = list(frontiers or [])


def _exploration(m: Map, **kw) -> FrontierExploration:
    return FrontierExploration(lambda: m.frontiers, lambda: m.scans > 0, lambda: (m.scans, m.known_m2), **kw)


def test_the_first_empty_frontier_list_is_not_the_site_covered():
    m = Map()
    e = _exploration(m, settle_scans=3, settle_m2=1.0)
    m.scan(grew_m2=300.0)  # a first scan from a cramped start: no standable goal yet
    assert e.goals() == [] and not e.covered()
    for _ in range(2):
        m.scan(grew_m2=0.4)  # standing still: the map barely changes
        assert not e.covered()
    m.scan(grew_m2=0.1)  # three scans on, 0.5 m^2 grown in all (< 1 m^2): settled
    assert e.covered()


def test_a_growing_map_restarts_the_wait_and_a_new_frontier_is_offered():
    m = Map()
    e = _exploration(m, settle_scans=2, settle_m2=1.0)
    m.scan(grew_m2=50.0)
    assert not e.covered()
    m.scan(grew_m2=0.9)
    m.scan(grew_m2=0.2)  # 1.1 m^2 since the list went empty: the map still grows, so not covered
    assert not e.covered()
    m.scan(grew_m2=0.0, frontiers=[(5.0, 5.0)])
    assert e.goals() == [(5.0, 5.0)]
    e.reached((5.0, 5.0))  # the walk there reveals it; it is not offered again
    m.scan(grew_m2=0.0, frontiers=[(5.2, 5.1)])
    assert e.goals() == [] and not e.covered()  # reaching a goal restarts the wait
    m.scan()
    assert not e.covered()
    m.scan()
    assert e.covered()


def test_an_unreachable_frontier_is_skipped_until_the_next_scan():
    m = Map()
    e = _exploration(m)
    m.scan(grew_m2=10.0, frontiers=[(3.0, 0.0), (8.0, 0.0)])
    e.drop([(3.0, 0.0)])
    assert e.goals() == [(8.0, 0.0)]
    m.scan(frontiers=[(3.1, 0.0), (8.0, 0.0)])  # the new map may open a way to it
    assert e.goals() == [(3.1, 0.0), (8.0, 0.0)]
    for _ in range(2):  # failed walks give a goal up for good
        e.failed((8.0, 0.0))
    m.scan(frontiers=[(3.1, 0.0), (8.0, 0.0)])
    assert e.goals() == [(3.1, 0.0)]


def test_a_lattice_is_covered_once_its_last_point_is_gone():
    grid = OccupancyGrid(blocked=np.zeros((50, 50), dtype=bool), x_min=0.0, y_min=0.0, resolution=0.2)
    e = LatticeExploration(grid, (0.0, 0.0, 10.0, 10.0), 9.0)
    assert e.goals() and not e.covered() and e.version() == 0
    e.drop(e.goals())
    assert e.covered()


@pytest.mark.parametrize("kw, words", [({"settle_scans": 0}, "settle_scans"), ({"settle_m2": -1.0}, "settle_m2"),
                                        ({"settle_scans": True}, "settle_scans")])
def test_bad_settle_parameters_give_a_clear_error(kw, words):
    with pytest.raises(ValueError, match=words):
        _exploration(Map(), **kw)
