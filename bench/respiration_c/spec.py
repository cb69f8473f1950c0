"""A clip's spec, drawn from (family, seed): every random choice the renderer needs, as plain JSON data."""

from __future__ import annotations

from typing import Any

import numpy as np

FAMILIES = ("still", "rocking", "shift", "irregular", "apnoea", "nosignal")
RESOLUTIONS = ((160, 120), (192, 144), (256, 144), (240, 180), (320, 180), (320, 240), (400, 300), (480, 270),
               (480, 360), (640, 360), (640, 480), (720, 405))
FPS = (12.0, 15.0, 20.0, 24.0, 25.0, 30.0, 48.0, 60.0)
FPS_WEIGHTS = (0.2, 0.2, 0.15, 0.1, 0.1, 0.12, 0.07, 0.06)
COST_MAX = 18e6  # a clip's render + estimate budget (clip_cost units, about microseconds on this machine)
RENDER_MAX_WIDTH = 320  # as render.RENDER_MAX_WIDTH (not imported: the spec must not depend on the renderer)


def clip_cost(width: int, height: int, fps: float, duration: float, renders: int = 1) -> float:
    """Rough cost of rendering and estimating a clip: per frame an overhead, ray casting ``renders`` images at
    the render size, and the sensor, compression and estimator per stream pixel."""
    scale = min(1.0, RENDER_MAX_WIDTH / width)
    return fps * duration * (5000 + 0.55 * renders * width * height * scale * scale + 0.3 * width * height)
FABRICS = ("plaid", "stripes", "camo", "plain")
GROUNDS = {"gravel": [0.42, 0.4, 0.36], "grass": [0.16, 0.32, 0.1], "concrete": [0.5, 0.5, 0.48],
           "rubble": [0.45, 0.43, 0.4]}
PALETTE = [[0.5, 0.08, 0.06], [0.1, 0.15, 0.4], [0.08, 0.3, 0.12], [0.6, 0.55, 0.4], [0.15, 0.15, 0.15],
           [0.7, 0.7, 0.68], [0.35, 0.25, 0.12], [0.75, 0.45, 0.1], [0.25, 0.35, 0.2], [0.55, 0.2, 0.35]]
CAMO = [[0.22, 0.26, 0.14], [0.33, 0.28, 0.17], [0.12, 0.13, 0.08], [0.45, 0.42, 0.3]]
SKINS = [[0.62, 0.42, 0.32], [0.45, 0.28, 0.18], [0.25, 0.15, 0.09], [0.7, 0.52, 0.42]]


def _f(v: Any) -> float:
    return float(v)


def _colours(rng: np.random.Generator, n: int) -> list[list[float]]:
    idx = rng.choice(len(PALETTE), n, replace=False)
    return [[_f(c * rng.uniform(0.85, 1.15)) for c in PALETTE[i]] for i in idx]


def _clothing(rng: np.random.Generator) -> dict[str, Any]:
    shirt, trousers = (str(rng.choice(FABRICS)) for _ in range(2))
    return {"shirt": shirt, "trousers": trousers,
            "shirt_colours": CAMO if shirt == "camo" else _colours(rng, 3),
            "trouser_colours": CAMO if trousers == "camo" else _colours(rng, 3),
            "scale_m": _f(rng.uniform(0.015, 0.07)), "angle": _f(rng.uniform(0, np.pi))}


def _body(rng: np.random.Generator, plain: bool) -> dict[str, Any]:
    return {"kind": "person", "scale": _f(rng.uniform(0.85, 1.1)), "thickness": _f(rng.uniform(0.16, 0.23)),
            "belly": _f(rng.uniform(0.0, 0.05)), "head_turn": _f(rng.uniform(-0.03, 0.03)),
            "arm_left_deg": _f(rng.uniform(3, 35)), "arm_right_deg": _f(rng.uniform(3, 35)),
            "leg_spread": _f(rng.uniform(0.0, 0.12)), "chest_x": _f(rng.uniform(0.32, 0.38)),
            "belly_x": _f(rng.uniform(0.1, 0.17)),
            "folds_m": _f(rng.uniform(0.004, 0.01) if plain else rng.uniform(0.001, 0.004)),
            "fold_scale_m": _f(rng.uniform(0.02, 0.05)), "skin": SKINS[int(rng.integers(len(SKINS)))],
            "hair": [_f(v) for v in rng.uniform(0.03, 0.2) * np.array([1.0, 0.8, 0.6])]}


def _regular(rng: np.random.Generator, rate: float) -> dict[str, Any]:
    return {"kind": "regular", "rate_bpm": _f(rate), "period_cv": _f(rng.uniform(0.02, 0.08)),
            "amp_cv": _f(rng.uniform(0.04, 0.15)), "inhale_share": _f(rng.uniform(0.3, 0.45)),
            "rest_share": _f(rng.uniform(0.0, 0.2)), "power": _f(rng.uniform(1.0, 1.8))}


def _irregular(rng: np.random.Generator) -> dict[str, Any]:
    kind = str(rng.choice(["cheyne_stokes", "clusters", "alternating", "ataxic"]))
    shape = {"inhale_share": _f(rng.uniform(0.3, 0.45)), "rest_share": _f(rng.uniform(0.0, 0.12)),
             "power": _f(rng.uniform(1.0, 1.6))}
    if kind == "cheyne_stokes":
        return {"kind": kind, "rate_bpm": _f(rng.uniform(16, 30)), "cycle_s": _f(rng.uniform(25, 45)),
                "pause_s": _f(rng.uniform(6, 14)), **shape}
    if kind == "clusters":
        return {"kind": kind, "rate_bpm": _f(rng.uniform(16, 32)), "min_breaths": 2, "max_breaths": 6,
                "pause_s": [_f(rng.uniform(3, 5)), _f(rng.uniform(6, 10))], **shape}
    if kind == "alternating":
        return {"kind": kind, "slow_bpm": _f(rng.uniform(6, 12)), "fast_bpm": _f(rng.uniform(26, 40)),
                "phase_s": [_f(rng.uniform(3, 5)), _f(rng.uniform(6, 10))],
                "pause_chance": _f(rng.uniform(0.0, 0.5)), **shape}
    return {"kind": kind, "rate_bpm": _f(rng.uniform(12, 24)), "period_cv": _f(rng.uniform(0.35, 0.6)),
            "amp_cv": _f(rng.uniform(0.35, 0.6)), "pause_chance": _f(rng.uniform(0.1, 0.3)), **shape}


def _osc_motion(rng: np.random.Generator, rate_bpm: float, duration: float) -> dict[str, Any]:
    kind = str(rng.choice(["roll", "pivot", "slide", "camera"]))
    if rng.uniform() < 0.35:  # near the breathing rate: the hard case
        freq = rate_bpm / 60 * rng.uniform(0.75, 1.35)
    else:
        freq = rng.uniform(0.1, 1.2)
    m: dict[str, Any] = {"kind": kind, "freq_hz": _f(np.clip(freq, 0.1, 1.2)), "phase": _f(rng.uniform(0, 2 * np.pi)),
                         "wander": _f(rng.uniform(0, 0.8)), "wander_s": _f(rng.uniform(8, 20)),
                         "harmonic": _f(rng.uniform(0, 0.3))}
    if rng.uniform() < 0.3:
        a = rng.uniform(1, duration * 0.4)
        m["bout"] = [_f(a), _f(min(duration - 1, a + rng.uniform(6, 15)))]
    if kind == "roll":
        m.update(amp=_f(rng.uniform(2, 8)), axis_z=_f(rng.uniform(0.0, 0.1)))
    elif kind == "pivot":
        m.update(amp=_f(rng.uniform(2, 7)))
    elif kind == "slide":
        m.update(amp=_f(rng.uniform(0.01, 0.05)), yaw_amp=_f(rng.uniform(0, 2)))
    else:
        m.update(amp=_f(rng.uniform(0.005, 0.03)), pitch_amp=_f(rng.uniform(0.3, 2.0)),
                 yaw_amp=_f(rng.uniform(0.3, 2.0)))
    return m


def _shift(rng: np.random.Generator, duration: float) -> dict[str, Any]:
    n = int(rng.integers(1, 3))
    starts = sorted(rng.uniform(0.2 * duration, 0.75 * duration, n))
    if n == 2 and starts[1] - starts[0] < 6:
        starts = [starts[0]]
    events = []
    for s in starts:
        mag = rng.uniform(0.03, 0.15)
        ang = rng.uniform(0, 2 * np.pi)
        delta = [mag * np.cos(ang), mag * np.sin(ang), rng.uniform(-10, 10), rng.uniform(-8, 8)]
        events.append({"start": _f(s), "length": _f(rng.uniform(0.5, 2.0)), "delta": [_f(v) for v in delta]})
    return {"kind": "shift", "events": events}


def sample_spec(family: str, seed: int) -> dict[str, Any]:
    """Every choice for clip (family, seed); the same arguments always give the same spec."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; expected one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng([seed, 1])
    width, height = RESOLUTIONS[int(rng.integers(len(RESOLUTIONS)))]
    fps = float(rng.choice(FPS, p=FPS_WEIGHTS))
    lo, hi = {"irregular": (35, 60), "apnoea": (32, 60), "shift": (20, 45)}.get(family, (10, 50))
    duration = float(rng.uniform(lo, hi))
    moving = family in ("rocking", "shift")
    shutter = "rolling" if moving and rng.uniform() < 0.3 else "blur" if moving and rng.uniform() < 0.4 else "global"
    renders = 1 if shutter == "global" else 2
    while clip_cost(width, height, fps, duration, renders) > COST_MAX:  # too costly: one step down at random
        options = [k for k, ok in (("fps", fps > FPS[0]), ("duration", duration > lo),
                                   ("size", width * height > RESOLUTIONS[0][0] * RESOLUTIONS[0][1])) if ok]
        if not options:
            break
        step = options[int(rng.integers(len(options)))]
        if step == "fps":
            fps = float(max(f for f in FPS if f < fps))
        elif step == "duration":
            duration = max(float(lo), duration * 0.8)
        else:
            width, height = max((r for r in RESOLUTIONS if r[0] * r[1] < width * height), key=lambda r: r[0] * r[1])
    clothing = _clothing(rng)
    body = _body(rng, clothing["shirt"] == "plain")
    breathing: dict[str, Any] = {"depth_m": _f(rng.uniform(0.003, 0.03)), "chest_share": _f(rng.uniform(0.1, 0.9)),
                                 "belly_lag_s": _f(rng.uniform(0.0, 0.3))}
    motion: dict[str, Any] = {"kind": "none"}
    variant = "person"
    rate = float(rng.uniform(6, 40))
    s = body["scale"]
    target = [(body["chest_x"] - 0.08) * s + _f(rng.uniform(-0.05, 0.05)), _f(rng.uniform(-0.04, 0.04)), 0.12]
    view = float(rng.uniform(0.45, 1.3))
    if family == "still":
        breathing["pattern"] = _regular(rng, rate)
    elif family == "rocking":
        rate = float(rng.uniform(8, 35))
        breathing["pattern"] = _regular(rng, rate)
        motion = _osc_motion(rng, rate, duration)
    elif family == "shift":
        breathing["pattern"] = _regular(rng, float(rng.uniform(8, 35)))
        motion = _shift(rng, duration)
    elif family == "irregular":
        breathing["pattern"] = _irregular(rng)
    elif family == "apnoea":
        pat = _regular(rng, float(rng.uniform(10, 25)))
        pauses, t = [], float(rng.uniform(3, 10))
        for _ in range(int(rng.integers(1, 3))):
            length = float(rng.uniform(11, 18))
            if t + length > duration - 3:
                break
            pauses.append([_f(t), _f(t + length)])
            t += length + float(rng.uniform(6, 14))
        if not pauses:
            pauses = [[_f(2.0), _f(min(duration - 1.0, 14.0))]]
        pat["pauses"] = pauses
        breathing["pattern"] = pat
    else:
        variant = str(rng.choice(["mannequin", "forehead", "limb", "blanket"]))
        breathing["pattern"] = {"kind": "none"}
        if variant == "forehead":
            target = [0.69 * s + _f(rng.uniform(-0.02, 0.02)), body["head_turn"], 0.17 * s]
            view = float(rng.uniform(0.15, 0.3))
        elif variant == "limb":
            target = [_f(rng.uniform(-0.6, -0.15)) * s, 0.1 * s, 0.1]
            view = float(rng.uniform(0.2, 0.4))
        elif variant == "blanket":
            body = {"kind": "blanket", "half_length": _f(rng.uniform(0.6, 0.9)),
                    "half_width": _f(rng.uniform(0.35, 0.5))}
            target = [_f(rng.uniform(-0.1, 0.3)), _f(rng.uniform(-0.1, 0.1)), 0.02]
    distance = float(rng.uniform(0.8, 2.5))
    vfov_half = np.degrees(np.arctan(view * height / width / 2 / distance))
    elevation = float(max(rng.uniform(25, 72), vfov_half + 12))
    camera = {"target": target, "distance_m": _f(distance), "view_m": _f(view), "elevation_deg": _f(elevation),
              "azimuth_deg": _f(rng.uniform(0, 360)), "roll_deg": _f(rng.uniform(-6, 6)),
              "tremor_deg": _f(rng.uniform(0.0, 0.08))}
    gname = str(rng.choice(list(GROUNDS)))
    ground = {"kind": gname, "colour": [_f(c * rng.uniform(0.8, 1.2)) for c in GROUNDS[gname]]}
    clouds = [[_f(rng.uniform(0, duration)), _f(rng.uniform(1.5, 5)), _f(rng.uniform(0.2, 0.6))]
              for _ in range(int(rng.integers(0, 3)))]
    light = {"azimuth_deg": _f(rng.uniform(0, 360)), "elevation_deg": _f(rng.uniform(20, 80)),
             "drift_deg_per_s": _f(rng.uniform(-0.5, 0.5)), "sun": _f(rng.uniform(0.3, 1.0)),
             "ambient": _f(rng.uniform(0.25, 0.6)), "clouds": clouds,
             "tint": [_f(v) for v in rng.uniform(0.85, 1.15, 3)]}
    sensor = {"vignette": _f(rng.uniform(0, 0.35)), "exposure_target": _f(rng.uniform(0.12, 0.3)),
              "exposure_tau_s": _f(rng.uniform(0.5, 4)), "exposure_drift": _f(rng.uniform(0, 0.08)),
              "drift_s": _f(rng.uniform(10, 40)), "shot": _f(rng.uniform(0.0005, 0.004)),
              "read_noise": _f(rng.uniform(0.5, 3.0)), "defocus_px": _f(rng.uniform(0, 1.2)),
              "jpeg_quality": int(rng.choice([35, 50, 65, 75, 85, 95, 100])),
              "rolling_shutter_s": _f(rng.uniform(0.015, 0.033)) if shutter == "rolling" else 0.0,
              "motion_blur_s": _f(rng.uniform(0.01, 0.04)) if shutter == "blur" else 0.0}
    return {"family": family, "seed": int(seed), "variant": variant, "width": width, "height": height, "fps": fps,
            "duration_s": _f(duration), "stamp_jitter": _f(rng.uniform(0, 0.15)), "drop_rate": _f(rng.uniform(0, 0.02)),
            "body": body, "clothing": clothing, "breathing": breathing, "motion": motion, "camera": camera,
            "ground": ground, "light": light, "sensor": sensor}
