"""The amputation decision's parameters, each with its meaning and unit (:class:`AmputationConfig`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from skills.physiology.triangulation import RansacConfig

DecisionMethod = Literal["likelihood", "thesis"]


@dataclass(frozen=True)
class AmputationConfig:
    """What the per-limb decision (:mod:`~skills.physiology.limb_decision`) needs: nine numbers.

    - ``min_views`` (views): a joint needs this many agreeing views before its limb is tested at all. Two,
      the least a point takes: how loosely two views fix it is the covariance's to say, and a short capture
      (three or four views, one of them confused at a joint) is then decided instead of abstaining.
    - ``pixel_floor_px`` (pixels): the smallest detection noise a joint's covariance assumes, however
      tightly its few views happen to agree.
    - ``joint_floor_m`` (metres, one SD): how far a detector's joint may sit from the anatomical joint
      whatever the views (a keypoint is on the skin, or on the limb's edge), added to every joint.
    - ``segment_cv`` (a share): the spread between adults of a segment-to-stature share (Drillis and
      Contini's shares vary by 3-5 % in adult survey data; 5 % here, the torso included).
    - ``side_cv`` (a share): how much an adult's left and right segments differ (bilateral asymmetry of
      limb segments is 1-2 % of their length; 2 % here).
    - ``stump_sd_m`` (metres, one SD): how far from a stump's end above the joint the detector puts the
      two joints the stump lacks (below the joint, where it puts the end joint is within the level's spread).
    - ``max_kept`` (a share): the longest stump modelled, as a share of its segment (the stump's length is
      taken uniform from just below the joint to this).
    - ``llr_amputation`` and ``llr_normal`` (nats): the log-likelihood ratio (stump over intact) above
      which a limb is called amputated, and below minus which it is called normal; in between it is
      ``not_testable``. A false amputation costs more than a missed one, so the first is the larger.

    ``method`` picks the likelihood test (default) or the thesis' literal ratios (0.4 and 0.5, constants of
    :mod:`~skills.physiology.limb_decision`, for comparison); ``ransac`` is the triangulation's.
    """

    min_views: int = 2
    pixel_floor_px: float = 2.0
    joint_floor_m: float = 0.015
    segment_cv: float = 0.05
    side_cv: float = 0.02
    stump_sd_m: float = 0.03
    max_kept: float = 0.85
    llr_amputation: float = 6.0
    llr_normal: float = 2.0
    method: DecisionMethod = "likelihood"
    ransac: RansacConfig = field(default_factory=RansacConfig)
