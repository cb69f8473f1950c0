"""The amputation checks' thresholds, each with what it decides (:class:`AmputationConfig`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from skills.physiology.triangulation import RansacConfig


@dataclass(frozen=True)
class AmputationConfig:
    """Thresholds: the thesis' two ratios, the limb's reach on the torso's scale, and the view guard.

    The scale is the torso (same-side shoulder to hip) when its joints are trusted, its two sides agree
    within ``torso_side_tolerance``, its length is an adult's within ``adult_margin`` and its shoulder
    width is typical within ``torso_width_tolerance``; else the other side when it is testable and intact
    with a reach no longer than a 2.1 m adult's (within ``adult_margin``); else only an adult's shortest
    reach (``min_adult_reach_m``).
    With a scale, ``share`` is the limb's reach (upper plus lower segment) over the scale's, and the limb
    is

    - ``amputation`` when ``share`` < ``stump_reach`` (above the joint both segments go); or when
      ``share`` < ``short_reach`` and the lower segment is under ``normal_intra`` of the upper (the thesis'
      intra-limb check, which is sure under ``intra_ratio`` less ``doubt_margin`` and marginal above), or
      under ``left_right_ratio`` of the other side's (the thesis' left-right check, on the segment every
      amputation shortens), or, on the torso's scale, ``share`` under ``stump_like_reach[0]`` with the lower
      segment under ``stump_like_reach[1]`` of the upper (a stump below the joint keeps some 70 % of the
      reach, and its end joint is often predicted past the stump's end), or, on a leg, whatever the reach, a
      shank under ``intra_ratio`` of the thigh and under ``stump_lower`` of the typical (or the other side's)
      shank (a stump keeps a third of it; the thigh reads long when the hip is triangulated inside the
      body). A stump below the joint keeps at most the upper segment and half the lower, under 80 % of the
      reach, so a short lower segment on a longer limb is a misplaced joint, not a stump; an upper arm over
      ``long_upper`` of the typical says its elbow is misplaced towards the wrist, not that the forearm is a
      stump; and a lower segment at least ``intact_lower[0]`` of the typical (or of the other side's) is
      whole, so a limb short with one is short by its upper segment alone: its root is misplaced, not its
      end a stump;
    - ``normal`` when the lower segment is at least ``intra_ratio`` of the upper and ``share`` is at least
      ``short_reach`` (and, against the other side, at most its inverse: two intact sides differ little);
    - otherwise too close to call. Without a scale, the intra-limb check alone calls an amputation (or a
      reach under ``stump_reach`` of any adult's) on a limb shorter than ``short_reach`` of a 2.1 m
      adult's reach (no stump is longer) and, on an arm, with an upper arm no longer than a 2.1 m adult's
      (as ``long_upper``), and ``normal`` needs ``normal_intra`` and an adult's reach.

    Two spans survive no amputation at full length (:func:`_span_intact`): a root-to-end chord within
    ``intact_chord`` of the typical reach, or a lower segment within ``intact_lower`` of the typical one,
    calls a limb ``normal`` that would otherwise not be testable. The torso also needs its shoulder line
    within ``max_torso_twist_deg`` of the hip line and, when a trusted nose is near and ``nose_rise``
    torso lengths above the shoulders, the nose no more than ``facing_margin_m`` behind the chest.

    A segment over ``max_segment_margin`` times a 2.1 m adult's, a lower segment over ``max_intra_ratio`` of
    the upper or a ``share`` over ``max_reach`` is a triangulation failure: not testable.

    A joint is trusted when at least ``min_views`` views, and ``min_view_fraction`` of the views with a
    person, agree on it (their rays pass within the estimator's tolerance), their viewing directions span
    ``min_spread_deg`` or more, the RMS reprojection error of its inliers is under ``max_rms_error_m``
    metres at the joint, and no rival point is backed by ``min_rival_views`` or more other views and at
    least ``max_rival_share`` of the winner's support (two clusters of agreeing views: which one is the
    joint is a guess).

    The guard is asymmetric: a limb whose joints fall short only of ``min_view_fraction``, of the rival test
    or, for one joint of the three, of ``min_views`` (with ``min_views_normal`` views still agreeing) may
    still be called ``normal``, never ``amputation`` (nor, short of ``min_views``, serve as the other side's
    scale); and an amputation from a joint seen in fewer than ``min_views_amputation`` views also needs
    ``share`` under ``short_reach`` less ``doubt_margin``. A detector's errors pull a joint towards its parent
    (short limbs), and it finds a stump's end near that joint in most views, so a few views agreeing on an
    intact length are evidence for it; a short limb from a few views is exactly the thesis' Fig. 2.16 failure.
    From one side only (:func:`one_sided_views`) the asymmetry goes: a ``normal`` limb's middle and end joints
    need ``min_views_amputation`` views, ``min_views`` under their own label (:func:`unseen_from_one_side`),
    and on the limbs of the far side (:func:`far_side`) a stump whose end joint's place alone decides needs
    that joint in ``min_views_far_end`` views.
    Rival points are hypotheses too: a normal limb stands only when no rival backed by ``normal_rival_share``
    of the winner's support looks amputated; an arm's stump that two views or fewer tell from an intact
    arm, and fewer than ``min_views_amputation`` see on its own, yields to a rival wrist of any support within
    ``intact_rival`` of an intact forearm's length from the elbow. A stump below the joint (by the
    intra-limb check, or under ``stump_reach`` on an upper segment at least ``whole_upper`` of the typical)
    rests on its end joint's place: when only one view tells that place from an intact limb's and it lies
    within the rays' tolerance of the middle joint, the end joint needs ``min_views`` views apart from other
    joints. And when the limb looks intact without any one of ``intact_without_one`` of the views its end joint
    rests on or more (:func:`rests_on_these_views`), the stump is the product of those exact views, and the
    limb is not testable; from one side of the casualty only, so it is when fewer than ``one_side_survivors``
    of the runs without one of those views still call it an amputation (0 turns this off).
    """

    intra_ratio: float = 0.40
    left_right_ratio: float = 0.50
    doubt_margin: float = 0.05
    normal_intra: float = 0.50
    stump_reach: float = 0.60
    whole_upper: float = 0.80
    short_reach: float = 0.80
    stump_like_reach: tuple[float, float] = (0.75, 0.60)
    stump_lower: float = 0.50
    min_adult_reach_m: tuple[float, float] = (0.42, 0.62)  # arm, leg: a 1.45 m adult's
    max_intra_ratio: float = 1.6
    long_upper: float = 1.25
    max_reach: float = 1.4
    max_segment_margin: float = 1.3
    torso_side_tolerance: float = 0.25
    torso_width_tolerance: float = 0.30
    adult_margin: float = 0.10
    max_torso_twist_deg: float = 60.0
    facing_margin_m: float = 0.05
    nose_rise: float = 0.1
    min_views: int = 3
    min_views_amputation: int = 4
    min_views_normal: int = 2
    min_views_far_end: int = 5
    min_view_fraction: float = 0.15
    min_spread_deg: float = 60.0
    max_rms_error_m: float = 0.07
    min_rival_views: int = 4
    max_rival_share: float = 0.5
    normal_rival_share: float = 1.0
    intact_chord: tuple[float, float] = (0.85, 1.1)
    intact_lower: tuple[float, float] = (0.75, 1.25)
    intact_rival: tuple[float, float] = (0.65, 1.35)
    intact_without_one: float = 0.75
    one_side_survivors: int = 1
    ransac: RansacConfig = field(default_factory=RansacConfig)
