"""What one limb's segment lengths say on their own: ``amputation``, ``normal``, too close to call or
implausible, on the torso's or the other side's scale (:func:`judge_lengths`), and when the torso may
serve as that scale (:func:`torso_plausible`).

The views do not enter here; whether they are good enough for a verdict to stand is
:mod:`skills.physiology.limb_evidence`'s question.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import (
    KP, LIMBS, MAX_STATURE_M, REACH_OF_STATURE, SEGMENT_NAMES, SEGMENT_OF_STATURE, TORSO_JOINTS, TYPICAL_REACH,
    TYPICAL_SHOULDER_WIDTH, adult_torso, segment_length,
)


def torso_plausible(points: np.ndarray, config: AmputationConfig) -> bool:
    """Whether the torso can scale the limbs: both sides about as long and as long as an adult's, shoulders
    about as wide as typical, the shoulder line turned less than ``max_torso_twist_deg`` from the hip line,
    and the nose (when located) on the chest's side.

    A torso with a mis-triangulated hip or shoulder would make every segment look short or long; both hips
    misplaced alike keep the sides equal, but make a torso no adult between ``MIN_STATURE_M`` and
    ``MAX_STATURE_M`` has (within ``adult_margin``). Two shoulders whose labels crossed keep the sides equal
    and the width typical, but turn the shoulder line around: no spine twists that far. Shoulders and hips
    both crossed make a mirror image of the torso, which only the face tells from the real one: the nose lies
    some 10 cm in front of the chest, so one more than ``facing_margin_m`` behind it is the mirror image (a
    nose further than 0.6 torso lengths from the shoulders, or less than ``nose_rise`` torso lengths above
    them, is itself misplaced, as on a shoulder, and tells nothing). The chest faces where the spine and the
    shoulder line say, or the spine and the hip line: in a mirror image both lines are turned, while one
    misplaced shoulder (or hip) tilts only its own line's chest, and would make the real torso look mirrored.
    """
    sides = [segment_length(points, f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
    shoulder_line = points[KP["left_shoulder"]] - points[KP["right_shoulder"]]
    hip_line = points[KP["left_hip"]] - points[KP["right_hip"]]
    width, hips = float(np.linalg.norm(shoulder_line)), float(np.linalg.norm(hip_line))
    if not all(math.isfinite(v) and v > 1e-6 for v in (*sides, width, hips)):
        return False
    agree = min(sides) / max(sides) >= 1.0 - config.torso_side_tolerance
    adult = adult_torso(float(np.mean(sides)), config.adult_margin)
    shape = abs(width / np.mean(sides) / TYPICAL_SHOULDER_WIDTH - 1.0) <= config.torso_width_tolerance
    turn = float(shoulder_line @ hip_line) / (width * hips)
    shoulders = (points[KP["left_shoulder"]] + points[KP["right_shoulder"]]) / 2.0
    hip_centre = (points[KP["left_hip"]] + points[KP["right_hip"]]) / 2.0
    spine = shoulders - hip_centre
    chests = [np.cross(line, spine) for line in (shoulder_line, hip_line)]
    chests = [chest / norm for chest in chests if (norm := float(np.linalg.norm(chest))) > 1e-9]
    nose = points[KP["nose"]] - shoulders
    rise = float(nose @ spine) / max(float(np.linalg.norm(spine)), 1e-9)
    located = (np.all(np.isfinite(nose)) and bool(chests) and float(np.linalg.norm(nose)) <= 0.6 * float(np.mean(sides))
               and rise >= config.nose_rise * float(np.mean(sides)))
    facing = not located or any(float(nose @ chest) >= -config.facing_margin_m for chest in chests)
    return bool(agree and adult and shape and facing and turn >= math.cos(math.radians(config.max_torso_twist_deg)))


def shoulder_scale(points: np.ndarray, config: AmputationConfig) -> float:
    """The torso length the shoulder width implies, NaN when no adult's torso is that long (within
    ``torso_width_tolerance``): a shoulder triangulated onto the head would shrink every span's typical."""
    implied = segment_length(points, *TORSO_JOINTS[:2]) / TYPICAL_SHOULDER_WIDTH
    return implied if adult_torso(implied, config.torso_width_tolerance) else math.nan


def longest_segments(limb: str, config: AmputationConfig) -> tuple[float, float]:
    """The longest upper and lower segment any adult has: ``max_segment_margin`` times a 2.1 m adult's."""
    return tuple(config.max_segment_margin * SEGMENT_OF_STATURE[seg] * MAX_STATURE_M  # type: ignore[return-value]
                 for seg in SEGMENT_NAMES[limb.split("_")[1]])


def longest_reach(limb: str, config: AmputationConfig) -> float:
    """The longest reach (upper plus lower segment) the other side may have to serve as a scale: a typical
    2.1 m adult's, ``adult_margin`` more. A longer one has a joint misplaced and makes this limb look short."""
    return (1.0 + config.adult_margin) * MAX_STATURE_M * REACH_OF_STATURE[limb.split("_")[1]]


def percent(value: float) -> str:
    """A share as the reasons print it: 0.4 -> '40 %'."""
    return f"{100 * value:.0f} %"


@dataclass(frozen=True)
class LengthVerdict:
    """What a limb's lengths say on their own: ``amputation``, ``normal``, ``doubt`` or ``implausible``."""

    kind: str
    findings: str
    share: float = math.nan  # reach over the scale's, NaN without a scale
    marginal: bool = False  # an amputation by the short-reach rule alone, the intra-limb check silent
    upper_share: float = math.nan  # upper segment over the scale's typical one, on a reach under stump_reach


def judge_lengths(limb: str, upper: float, lower: float, torso: float, other: tuple[float, float] | None,
                  config: AmputationConfig) -> LengthVerdict:
    """Apply the proportion checks of :class:`AmputationConfig` to one limb's segment lengths.

    ``torso`` is NaN when the torso is not trusted; ``other`` is the other side's (upper, lower) when that
    side may serve as the scale.
    """
    kind = limb.split("_")[1]
    seg_up, seg_low = SEGMENT_NAMES[kind]
    if not (math.isfinite(upper) and math.isfinite(lower) and upper > 1e-9):
        return LengthVerdict("implausible", f"{seg_up} has no length")
    intra, reach = lower / upper, upper + lower
    longest = dict(zip((seg_up, seg_low), longest_segments(limb, config)))
    too_long = [f"{seg} {length:.3f} m is over {longest[seg]:.3f} m, {percent(config.max_segment_margin)} of a "
                f"{MAX_STATURE_M:.1f} m adult's" for seg, length in ((seg_up, upper), (seg_low, lower)) if length > longest[seg]]
    scale_reach = TYPICAL_REACH[kind] * torso if math.isfinite(torso) else (math.nan if other is None else sum(other))
    shortest = config.min_adult_reach_m[0 if kind == "arm" else 1]
    # Cut above the joint, both segments are a few centimetres long and their ratio means nothing.
    stump_limit = config.stump_reach * (scale_reach if math.isfinite(scale_reach) else shortest)
    lower_share = SEGMENT_OF_STATURE[seg_low] / (SEGMENT_OF_STATURE[seg_up] + SEGMENT_OF_STATURE[seg_low])
    both_short = reach < stump_limit and lower < stump_limit * lower_share
    if intra > config.max_intra_ratio and not both_short:
        too_long.append(f"{seg_low} is {percent(intra)} of the {seg_up} (> {percent(config.max_intra_ratio)})")
    if too_long:
        return LengthVerdict("implausible", "; ".join(too_long))
    intra_text = f"{seg_low} {lower:.3f} m is {percent(intra)} of the {seg_up} {upper:.3f} m" + (
        f" (< {percent(config.intra_ratio)})" if intra < config.intra_ratio else "")
    # Every amputation shortens the lower segment (above the joint it is gone): an upper segment short
    # on its own is its root triangulated off the body, a shoulder on the head or a hip inside the torso.
    side_short = []
    if other is not None and lower < config.left_right_ratio * other[1]:
        side_short.append(f"{seg_low} is {percent(lower / other[1])} of the other side's "
                          f"(< {percent(config.left_right_ratio)})")
    clear = config.intra_ratio - config.doubt_margin
    misplaced = ""
    if math.isfinite(scale_reach):
        share = reach / scale_reach
        scale = f"reach {reach:.3f} m is {percent(share)} of " + (
            f"the typical for a {torso:.2f} m torso" if math.isfinite(torso) else "the other side's")
        if share > config.max_reach:
            return LengthVerdict("implausible", f"{scale} (> {percent(config.max_reach)})", share)
        upper_share = upper / (scale_reach * (1.0 - lower_share))
        # Every amputation shortens the lower segment: one as long as the span check calls whole
        # (``intact_lower``) leaves the reach short by the upper segment alone, its root misplaced.
        typical_lower = scale_reach * lower_share if other is None or math.isfinite(torso) else other[1]
        lower_whole = lower >= config.intact_lower[0] * typical_lower
        whose = "the typical" if math.isfinite(torso) else "the other side's"
        # A stump below the elbow leaves the upper arm whole: a much longer one has its elbow misplaced
        # towards the wrist, which also shortens the forearm. (A long thigh is mostly a hip triangulated
        # inside the body, which leaves the shank as it is.)
        stump_below = kind == "leg" or upper_share <= config.long_upper
        if lower_whole:
            misplaced = f"; the {seg_low} is {percent(lower / typical_lower)} of {whose}: the {LIMBS[limb][0]} is misplaced"
        elif not stump_below:
            misplaced = f"; the {seg_up} is {percent(upper_share)} of the typical: the {LIMBS[limb][1]} is misplaced"
        if share < config.stump_reach and not lower_whole:
            return LengthVerdict("amputation", f"{scale} (< {percent(config.stump_reach)})", share, upper_share=upper_share)
        # On the torso's scale, a reach as short as a stump's below the joint (the upper segment and a third
        # of the lower) is one even when its end joint is predicted some way past the stump's end.
        by_ratio = intra < config.normal_intra or bool(side_short)
        stump_like = math.isfinite(torso) and share < config.stump_like_reach[0] and intra < config.stump_like_reach[1]
        if share < config.short_reach and (by_ratio or stump_like) and stump_below and not lower_whole:
            stump_text = [] if by_ratio else [
                f"reach under {percent(config.stump_like_reach[0])}: a stump's below the {LIMBS[limb][1]}"]
            return LengthVerdict("amputation", "; ".join([f"{intra_text}, {scale} (< {percent(config.short_reach)})"]
                                                    + side_short + stump_text), share, marginal=intra >= clear)
        # A long thigh leaves the shank as it is (see stump_below): a short shank is a stump whatever the reach.
        if kind == "leg" and intra < config.intra_ratio and lower < config.stump_lower * typical_lower:
            return LengthVerdict("amputation", f"{intra_text} and {percent(lower / typical_lower)} of {whose} (< "
                            f"{percent(config.stump_lower)}), {scale}: the {seg_up} is long by its root", share,
                            marginal=intra >= clear)
        longest_share = config.max_reach if math.isfinite(torso) else 1.0 / config.short_reach  # two sides differ little
        if intra >= config.intra_ratio and config.short_reach <= share <= longest_share:
            return LengthVerdict("normal", f"{seg_low}/{seg_up} {percent(intra)}, {scale}", share)
    else:
        scale = f"reach {reach:.3f} m (no torso or other side to compare)"
        if reach < config.stump_reach * shortest:
            return LengthVerdict("amputation", f"{scale} is under {percent(config.stump_reach)} of any adult's ({shortest:.2f} m)")
        # Without a scale, "full reach" is the reach no stump of even a 2.1 m adult attains.
        full = config.short_reach * MAX_STATURE_M * REACH_OF_STATURE[kind]
        # As ``long_upper`` with a scale: a stump below the elbow leaves an upper arm whole, and no longer
        # than the tallest adult's; a longer one has its elbow misplaced towards the wrist.
        longest_upper = MAX_STATURE_M * SEGMENT_OF_STATURE[seg_up]
        stump_below = kind == "leg" or upper <= longest_upper
        if not stump_below:
            misplaced = (f"; the {seg_up} {upper:.3f} m is longer than a {MAX_STATURE_M:.1f} m adult's "
                         f"({longest_upper:.3f} m): the {LIMBS[limb][1]} is misplaced")
        if intra < clear and reach < full and stump_below:
            return LengthVerdict("amputation", f"{intra_text}, {scale}")
        if intra >= config.normal_intra and reach >= shortest:
            return LengthVerdict("normal", f"{seg_low}/{seg_up} {percent(intra)}, {scale}")
    return LengthVerdict("doubt", f"{seg_low}/{seg_up} {percent(intra)}, {scale}: between a stump and an intact limb"
                    f"{misplaced}", share if math.isfinite(scale_reach) else math.nan)
