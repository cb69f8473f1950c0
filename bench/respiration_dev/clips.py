"""The respiration DEV generator: chest clips with nuisances as randomised families (the `--dev` group).

Written apart from both the simulator's chest view (``hardware/sim/chest_view.py``) and the frozen
out-of-family sets (``bench/offfamily``, never read while writing this), so the skill has a third, different
renderer to be developed against. It is in-family to the skill once tuned on it: the frozen sets A and B,
not this, are the out-of-family figure.

A scene is a static floor and a body layer (a soft ellipse of its own texture) that moves rigidly (translation
and a small rotation about a pivot below the chest) over it; the breath is a local, non-rigid swelling and
rise of the chest inside the body layer. The camera shakes a little; lighting drifts; noise and JPEG follow.
Families: ``still``, ``rocking`` (whole-clip or a bout, 0.1-1.2 Hz or within -25/+30 % of the breathing rate,
4-10 px at 160 px width, with an amplitude that waxes and wanes, a wandering frequency, second and third
harmonics of the sway and a rotation that leads or lags the translation; in some the body fills most of the
frame, so little still floor is left to tell the rocking from camera shake, and in others the whole scene
sways, floor included), ``shift``
(one move of up to 25 px in about a second), ``irregular`` (slow/fast/paused phases every few seconds),
``apnoea`` (long pauses) and ``nosignal`` (a forehead close-up, no breathing).

Four more motion families (resp7), each a way rocking is NOT a rigid motion of the image, with the rocking's
frequencies (near the breath in a third of them), waxing amplitude, wandering frequency and harmonics:
``roll`` (the torso, an elliptic cylinder, rolls about its long axis before a perspective camera: its image is
foreshortened, its width and the chest's apparent area change with the roll, and its Lambert shading changes
with the angle to the light), ``hips`` (the upper body pivots at the hips inside the frame, the legs stay),
``camsway`` (the camera sways: the whole frame moves, the near body more than the far floor, with a bob along
the optical axis that expands and shrinks the image) and ``pulse`` (a mild rocking whose brightness pulses
with it: auto-exposure on the whole frame and a shading gradient across the body). And the camera turned
about its axis (the body lies any way in the image, so the breath lifts the chest in any image direction):
``tstill`` (still) and ``turned`` (rocking in any direction across the body, vertical in the image too).
And ``patterned`` (resp15): irregular breathing patterns drawn from respiratory physiology rather than from
independent slow/fast/paused phases (see ``PatternedSchedule``).

``hardstill`` (resp16): a still chest under hard imaging, 2-4 of: low light (shot and read noise, a 10-bit ADC
and a capped gain), defocus, mains flicker through a rolling shutter, a codec-like scheme (key frames and
skipped blocks) or JPEG at quality 10-30 with 4:2:0 chroma, a plain dark shirt, a small chest (a farther
camera); 160-720 px, 12-60 fps, 10-60 s, 6-40 BPM, with its own seeds and sizes (``HARD_SEED_BASE``). Its truth
is None only where no observer could see the breath (``hard_imaging.ideal_observer_snr`` below the Rose
criterion); none of dev_set(16)'s 16 clips is (their SNR is 54-6033), so every one has a rate to count.

``hardrock`` (resp18): the ``rocking`` family's motion (its draw, close-ups and whole-scene sway) under the same
hard imaging but without mains flicker, 160-720 px, 12-60 fps, 10-60 s, a 7-38 BPM breath, with its own seeds
(``HARD_ROCK_SEED_BASE``): the frozen sets' rocking differs from dev's in imaging, not only in motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from respiration_dev.hard_imaging import ROSE_SNR, Camera, draw_camera, ideal_observer_snr

FAMILIES = ("still", "rocking", "shift", "irregular", "apnoea", "nosignal", "roll", "hips", "camsway", "pulse",
            "turned", "tstill", "patterned", "hardstill", "hardrock")
MOTION_FAMILIES = ("rocking", "shift", "roll", "hips", "camsway", "pulse", "turned", "hardrock")  # right or withheld
RATE_FAMILIES = ("still", "tstill", *MOTION_FAMILIES, "hardstill")  # a regular breath at 7-38 BPM (6-40 hard)
ARRHYTHMIC_FAMILIES = ("irregular", "apnoea", "patterned")  # the truth's arrhythmic (and distress 1)
SEED_BASE = 5_550_000  # disjoint from the tests (< 1000), respiration_eval (900_000+) and the frozen sets
HARD_SEED_BASE = SEED_BASE + 50_000  # hardstill's own seeds and sizes: the same wherever it sits in FAMILIES
HARD_ROCK_SEED_BASE = HARD_SEED_BASE + 10_000  # hardrock's own seeds and sizes
HARD_CONDITIONS = ("dark", "blur", "flicker", "codec", "jpeg", "plain", "small")
ROCKING_FAMILIES = ("rocking", "hardrock")  # the rocking motion draw (close-ups, whole-scene sway)
HARD_FAMILIES = ("hardstill", "hardrock")  # filmed through ``hard_imaging``


@dataclass(frozen=True)
class DevClip:
    """One dev clip: its family, size, frame rate, length and the seed that fixes everything else."""

    family: str
    seed: int
    width: int
    height: int
    fps: float
    duration_s: float


def dev_set(per_family: int = 8) -> list[DevClip]:
    """``per_family`` clips of each family; most are small so the whole set runs in a few minutes."""
    rng = np.random.default_rng(SEED_BASE)
    clips = []
    for f_index, family in enumerate(FAMILIES):
        if family in HARD_FAMILIES:
            clips += _hard_clips(per_family, family)
            continue
        for i in range(per_family):
            big = rng.uniform() < 0.15
            width = int(rng.integers(400, 721)) if big else int(rng.integers(160, 240))
            height = int(width * rng.uniform(0.6, 0.85)) // 2 * 2
            fps = float(rng.choice([12.0, 15.0])) if big else float(rng.choice([12.0, 15.0, 20.0, 30.0, 60.0]))
            duration = float(rng.uniform(10.0, 15.0)) if big or fps > 30 else float(rng.uniform(14.0, 40.0))
            if family in ("irregular", "apnoea"):
                duration = max(duration, 20.0)
            if family == "patterned":  # 10-60 s from the clip's own draw, so the shared stream stays as it was
                seed = SEED_BASE + 1000 * f_index + i
                duration = float(np.random.default_rng([seed, 15]).uniform(10.0, 25.0 if big or fps > 30 else 60.0))
            clips.append(DevClip(family, SEED_BASE + 1000 * f_index + i, width, height, fps, duration))
    return clips


def _hard_clips(per_family: int, family: str = "hardstill") -> list[DevClip]:
    """A hard family's clips: 160-720 px (log-uniform), 12-60 fps, 10-60 s, at most 1200 frames."""
    base = HARD_SEED_BASE if family == "hardstill" else HARD_ROCK_SEED_BASE
    rng = np.random.default_rng(base)
    clips = []
    for i in range(per_family):
        width = int(round(float(np.exp(rng.uniform(np.log(160.0), np.log(720.0))))))
        height = int(width * rng.uniform(0.56, 0.85)) // 2 * 2
        fps = float(rng.choice([12.0, 15.0, 20.0]) if width > 400 else rng.choice([12.0, 15.0, 20.0, 25.0, 30.0, 60.0]))
        duration = min(float(rng.uniform(10.0, 60.0)), 1200.0 / fps)
        clips.append(DevClip(family, base + i, width, height, fps, duration))
    return clips


def _plain_cloth(rng: np.random.Generator, h: int, w: int, scale: float) -> np.ndarray:
    """A plain dark shirt: a faint weave and a few soft folds, little else for the flow to track."""
    colour = rng.uniform(20.0, 70.0, size=3)
    small = rng.standard_normal((max(2, int(h / (8 * scale))), max(2, int(w / (8 * scale))))).astype(np.float32)
    shade = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    shade *= float(rng.uniform(0.02, 0.06)) / max(float(shade.std()), 1e-6)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    for _ in range(int(rng.integers(2, 5))):  # a fold: a soft dark ridge along a random line
        angle, offset = rng.uniform(0, np.pi), rng.uniform(0.2, 0.8) * np.array([w, h])
        dist = (xx - offset[0]) * np.sin(angle) - (yy - offset[1]) * np.cos(angle)
        shade -= float(rng.uniform(0.05, 0.2)) * np.exp(-0.5 * (dist / (rng.uniform(1.0, 3.0) * scale)) ** 2)
    return np.clip(colour[None, None, :] * (1.0 + shade[..., None]), 0, 255).astype(np.float32)


def _texture(rng: np.random.Generator, h: int, w: int, colour: np.ndarray, scale: float) -> np.ndarray:
    """Band-limited noise at a random grain with a few blobs and stripes: something for the flow to track."""
    octaves = np.zeros((h, w), np.float32)
    for s in (scale, scale * 2.5, scale * 6.0):
        small = rng.standard_normal((max(2, int(h / s)), max(2, int(w / s)))).astype(np.float32)
        octaves += cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC) / (1 + s / scale)
    if rng.uniform() < 0.5:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        angle = rng.uniform(0, np.pi)
        octaves += 0.6 * np.sin((xx * np.cos(angle) + yy * np.sin(angle)) / rng.uniform(3.0, 9.0))
    octaves /= max(float(octaves.std()), 1e-6)
    tex = colour[None, None, :] * (1.0 + rng.uniform(0.15, 0.35) * octaves[..., None])
    return np.clip(tex, 0, 255).astype(np.float32)


class BreathSchedule:
    """Breaths as (start, duration, depth) with pauses between; phase(t) counts breaths (the truth)."""

    def __init__(self, family: str, rate_bpm: float, horizon_s: float, rng: np.random.Generator) -> None:
        starts, durs, depths = [], [], []
        t = -float(rng.uniform(0.0, 60.0 / rate_bpm))
        block_end, mult, pause_next = t, 1.0, False
        while t < horizon_s + 5.0:
            if family == "irregular" and t >= block_end:
                kind = rng.choice(["slow", "fast", "pause", "normal"], p=[0.3, 0.3, 0.25, 0.15])
                mult = {"slow": rng.uniform(0.45, 0.7), "fast": rng.uniform(1.4, 1.9), "normal": 1.0,
                        "pause": 1.0}[kind]
                pause_next = kind == "pause"
                block_end = t + float(rng.uniform(3.0, 7.0))
            if family == "apnoea" and t >= block_end:
                if starts:
                    t += float(rng.uniform(8.0, 14.0))
                block_end = t + float(rng.uniform(6.0, 12.0))
            if pause_next:
                t += float(rng.uniform(2.0, 4.0))
                pause_next = False
            jitter = 0.04 if family not in ("irregular",) else 0.12
            d = 60.0 / (rate_bpm * mult) * float(np.exp(jitter * rng.standard_normal()))
            starts.append(t)
            durs.append(d)
            depths.append(float(np.exp((0.25 if family == "irregular" else 0.06) * rng.standard_normal())))
            t += d
        self.starts, self.durs, self.depths = np.array(starts), np.array(durs), np.array(depths)
        self.splits = np.full(len(starts), 0.4)  # the inhalation's share of each breath

    def phase(self, t: float) -> float:
        """Breaths completed by ``t`` (fractional inside a breath, flat during a pause)."""
        i = int(np.searchsorted(self.starts, t, side="right") - 1)
        if i < 0:
            return 0.0
        return i + min(1.0, (t - self.starts[i]) / self.durs[i])

    def wave(self, t: float) -> float:
        """Chest excursion in [0, depth]: a quick inhalation and a slower exhalation."""
        i = int(np.searchsorted(self.starts, t, side="right") - 1)
        if i < 0:
            return 0.0
        u = (t - self.starts[i]) / self.durs[i]
        if u >= 1.0:
            return 0.0
        a = self.splits[i]
        v = 0.5 * u / a if u < a else 0.5 + 0.5 * (u - a) / (1.0 - a)
        return self.depths[i] * 0.5 * (1.0 - np.cos(2 * np.pi * v))

    def mean_rate_bpm(self, t0: float, t1: float) -> float:
        """Breaths counted per minute over [t0, t1]: what the scorer's average compares against."""
        return 60.0 * (self.phase(t1) - self.phase(t0)) / (t1 - t0)


class PatternedSchedule(BreathSchedule):
    """Irregular breathing as respiratory physiology patterns it, each irregular within its own clip.

    One pattern per clip, among those a clip that long holds at least once (a pattern whose cycle a short
    clip would not hold is left out of it):

    - ``alternating`` (any clip): tachypnoeic and bradypnoeic phases of 3-6 s strictly alternate, the tidal
      volume falling as the rate rises (depth ~ 1 / rate multiplier: fast phases shallow, slow phases deep,
      as the minute ventilation is held); a slow phase may open with a sigh (a breath 2.5x as deep and 1.5x
      as long, then a 1.5-3 s pause). Arrhythmic: the breath period changes by a factor of 2.5-5 between
      neighbouring phases, and a clip of 10 s or more holds one phase of each kind.
    - ``biot`` (clips of 18 s or more): clusters of 2-4 quick breaths (x1.3-1.8 the base rate, depths of their
      own) separated by pauses of 3-7 s, at least twice the cluster's breath period. Arrhythmic: a cluster and
      its pause last at most 15 s, so the clip holds a pause.
    - ``cheyne`` (clips of 30 s or more): Cheyne-Stokes: breaths waxing then waning in depth over 4-9 breaths
      (at most 18 s), then a pause of 4-7 s. Arrhythmic: the cycle is at most 25 s, so the clip holds a pause
      between breaths that the waxing depth makes shallow on either side.

    Every breath's inhalation takes 25-60 % of it (the split varies breath to breath) and its period jitters
    8 %. The truth is ``mean_rate_bpm``: breaths counted over the clip, as for ``BreathSchedule``.
    """

    def __init__(self, rate_bpm: float, horizon_s: float, rng: np.random.Generator) -> None:
        kinds = ["alternating"] + (["biot"] if horizon_s >= 19.0 else []) + (["cheyne"] if horizon_s >= 31.0 else [])
        weights = np.array([1.0, 1.0, 1.5][:len(kinds)])  # the longer patterns fit fewer clips: drawn more often
        self.pattern = str(rng.choice(kinds, p=weights / weights.sum()))
        starts, durs, depths = [], [], []
        t = -float(rng.uniform(0.0, 15.0))  # start anywhere in the pattern's cycle

        def breath(period: float, depth: float) -> float:
            d = period * float(np.exp(0.08 * rng.standard_normal()))
            starts.append(t)
            durs.append(d)
            depths.append(depth * float(np.exp(0.12 * rng.standard_normal())))
            return d

        fast = bool(rng.uniform() < 0.5)
        while t < horizon_s + 5.0:
            if self.pattern == "alternating":
                fast = not fast
                mult = min(float(rng.uniform(1.6, 2.2)), 50.0 / rate_bpm) if fast else \
                    max(float(rng.uniform(0.45, 0.65)), 6.0 / rate_bpm)
                end = t + float(rng.uniform(3.0, 6.0))
                if not fast and rng.uniform() < 0.35:  # a sigh, then a short pause
                    t += breath(1.5 * 60.0 / rate_bpm, 2.5) + float(rng.uniform(1.5, 3.0))
                while t < end:
                    t += breath(60.0 / (rate_bpm * mult), mult ** -1.0)
            elif self.pattern == "biot":
                period = 60.0 / (rate_bpm * float(rng.uniform(1.3, 1.8)))
                for _ in range(int(rng.integers(2, max(2, min(4, int(8.0 / period))) + 1))):
                    t += breath(period, float(np.exp(0.35 * rng.standard_normal())))
                t += max(float(rng.uniform(3.0, 7.0)), 2.0 * period)
            else:
                period = 60.0 / (rate_bpm * float(rng.uniform(1.2, 1.6)))
                n = max(4, min(int(rng.integers(5, 10)), int(18.0 / period)))
                for k in range(n):
                    t += breath(period, 0.25 + 1.5 * float(np.sin(np.pi * (k + 0.5) / n)))
                t += float(rng.uniform(4.0, 7.0))
        self.starts, self.durs, self.depths = np.array(starts), np.array(durs), np.array(depths)
        self.splits = rng.uniform(0.25, 0.6, len(starts))


class DevScene:
    """Renders one dev clip; ``frame(t)`` is a pure function of the clip and ``t``."""

    def __init__(self, clip: DevClip) -> None:
        self.clip = clip
        rng = np.random.default_rng([clip.seed, 31337])
        h, w, s = clip.height, clip.width, clip.width / 160.0
        self.scale = s
        self.rate_bpm = float(rng.uniform(7.0, 38.0) if clip.family in RATE_FAMILIES
                              else rng.uniform(12.0, 24.0))
        self.breaths = PatternedSchedule(self.rate_bpm, clip.duration_s + 1.0, rng) if clip.family == "patterned" \
            else BreathSchedule(clip.family, self.rate_bpm, clip.duration_s + 1.0, rng)
        self.close_up = clip.family == "nosignal"
        skin = np.array([rng.uniform(90, 150), rng.uniform(110, 170), rng.uniform(150, 220)])
        cloth = rng.uniform(40, 200, size=3)
        floor = rng.uniform(60, 170, size=3)
        self.floor = _texture(rng, h, w, floor, float(rng.uniform(2.0, 6.0)) * s)
        pad = int(0.35 * w)
        self.pad = pad
        self.body = _texture(rng, h + 2 * pad, w + 2 * pad, skin if self.close_up else cloth,
                             float(rng.uniform(1.5, 5.0)) * s)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        if clip.family in ("turned", "tstill"):  # the camera turned about its axis: image -> scene grid
            psi = float(np.random.default_rng([clip.seed, 779]).uniform(0.0, 2 * np.pi))
            c, sn = np.float32(np.cos(psi)), np.float32(np.sin(psi))
            ux, uy = xx - np.float32(w / 2), yy - np.float32(h / 2)
            xx, yy = c * ux - sn * uy + np.float32(w / 2), sn * ux + c * uy + np.float32(h / 2)
        self.xx, self.yy = xx, yy
        if self.close_up:  # the forehead fills the frame: no background, no breath
            self.mask = np.ones((h + 2 * pad, w + 2 * pad), np.float32)
        else:
            by, bx = np.mgrid[0:h + 2 * pad, 0:w + 2 * pad].astype(np.float32)
            cx, cy = pad + w * rng.uniform(0.4, 0.6), pad + h * rng.uniform(0.45, 0.6)
            ax, ay = w * rng.uniform(0.25, 0.42), h * rng.uniform(0.45, 0.8)
            if clip.family in ROCKING_FAMILIES and np.random.default_rng([clip.seed, 4242]).uniform() < 0.4:
                ax, ay = w * 0.75, h * 1.1  # a chest close-up: the rocking body fills most of the frame
            r = ((bx - cx) / ax) ** 2 + ((by - cy) / ay) ** 2
            self.mask = np.clip((1.0 - r) / 0.15, 0.0, 1.0).astype(np.float32)
        self.chest = (w * rng.uniform(0.4, 0.6), h * rng.uniform(0.35, 0.55))
        self.chest_sigma = w * rng.uniform(0.12, 0.22)
        self.breath_px = 0.0 if self.close_up else float(rng.uniform(0.8, 2.2)) * s  # peak rise
        self.swell = float(rng.uniform(0.01, 0.04))
        self.pivot = (w * rng.uniform(0.3, 0.7), h * rng.uniform(1.2, 2.0))
        self.shake_px = float(rng.uniform(0.0, 0.4)) * s
        self.shake_f = rng.uniform(0.5, 4.0, size=(2, 4))
        self.shake_p = rng.uniform(0, 2 * np.pi, size=(2, 4))
        self.light = (float(rng.uniform(0.0, 0.15)), float(rng.uniform(0.01, 0.08)), float(rng.uniform(0, 6.3)))
        self.noise = float(rng.uniform(0.5, 4.0))
        self.jpeg = int(rng.choice([35, 50, 70, 85, 95]))
        self.motion = self._motion(rng, clip)
        close_rocking = clip.family in ROCKING_FAMILIES and np.random.default_rng([clip.seed, 4242]).uniform() < 0.4
        # the whole scene sways (a stretcher, a swaying camera holder): the rocking's translation moves the
        # floor too, so it is the motion every cell shares; the body keeps its rotation over the floor
        self.frame_sway = (clip.family in ROCKING_FAMILIES and not close_rocking
                           and np.random.default_rng([clip.seed, 4243]).uniform() < 0.45)
        self.nonrigid = self._nonrigid(np.random.default_rng([clip.seed, 777]), (cx - pad, cy - pad, ax, ay)) \
            if clip.family in ("roll", "hips", "camsway", "pulse") else {}
        if self.nonrigid:
            self.motion = self.nonrigid["sway"]
        if clip.family == "turned":  # rocking in any direction across the body
            self.motion["dir"] = float(np.random.default_rng([clip.seed, 778]).uniform(-0.5 * np.pi, 0.5 * np.pi))
        self.camera: Camera | None = None
        self.conditions: set[str] = set()
        self.observer_snr = np.inf
        if clip.family in HARD_FAMILIES:
            self._harden(np.random.default_rng([clip.seed, 1616]), (cx, cy, ax, ay))

    def _harden(self, rng: np.random.Generator, body: tuple[float, float, float, float]) -> None:
        """``hardstill``: 2-4 hard conditions, a 6-40 BPM breath, and whether any observer could see it.

        "small": the body at 0.35-0.6 of its size (a farther camera), its chest and breath with it, so at 160 px
        the chest is a few dozen pixels across; "plain": a plain dark shirt (``_plain_cloth``); the others are
        the camera's (``hard_imaging.draw_camera``). The breath is measurable when the ideal observer's SNR of
        full inhalation against exhalation reaches the Rose criterion (``hard_imaging``); otherwise the truth
        is None, as for a clip with no breathing.
        """
        clip, s = self.clip, self.scale
        h, w, pad = clip.height, clip.width, self.pad
        if clip.family == "hardrock":  # the rocking's breath (drawn with its motion) under no mains flicker
            kinds = tuple(c for c in HARD_CONDITIONS if c != "flicker")
            self.conditions = set(rng.choice(kinds, size=int(rng.integers(2, 5)), replace=False).tolist())
        else:
            self.conditions = set(rng.choice(HARD_CONDITIONS, size=int(rng.integers(2, 5)), replace=False).tolist())
            self.rate_bpm = float(rng.uniform(6.0, 40.0))
            self.breaths = BreathSchedule("still", self.rate_bpm, clip.duration_s + 1.0, rng)
        if "plain" in self.conditions:
            self.body = _plain_cloth(rng, h + 2 * pad, w + 2 * pad, s)
        if "small" in self.conditions:
            k = float(rng.uniform(0.35, 0.6))
            _, _, ax, ay = body
            cx, cy = pad + self.chest[0], pad + self.chest[1] + 0.3 * k * ay  # the chest in the body's upper half
            by, bx = np.mgrid[0:h + 2 * pad, 0:w + 2 * pad].astype(np.float32)
            r = ((bx - cx) / (k * ax)) ** 2 + ((by - cy) / (k * ay)) ** 2
            self.mask = np.clip((1.0 - r) / 0.15, 0.0, 1.0).astype(np.float32)
            self.chest_sigma *= k
            self.breath_px *= k
        self.camera = draw_camera(rng, clip.fps, self.conditions)
        self._stamps = self.stamps()
        self._coded: tuple[int, np.ndarray] | None = None
        depth = float(np.max(self.breaths.depths))
        self.observer_snr = ideal_observer_snr(self.camera, self._radiance(0.0, 0.0), self._radiance(0.0, depth),
                                               clip.fps)

    def _hard_frame(self, t: float) -> np.ndarray:
        """The camera's frame at ``t``: the optics, the sensor and the coding; an inter frame is coded against
        the previous decoded frame, rebuilt from the key frame when frames are asked out of order."""
        cam, fps = self.camera, self.clip.fps
        n = max(0, int(round(t * fps - 0.15)))
        if cam.gop <= 0:
            return cam.code(self._sensed(t))
        key = n - n % cam.gop
        if self._coded is not None and self._coded[0] == n:
            return self._coded[1].copy()
        if self._coded is not None and key < self._coded[0] < n:
            m, ref = self._coded
        else:
            m, ref = key, cam.code(self._sensed(self._stamp(key)))
        for i in range(m + 1, n + 1):
            ref = cam.inter(self._sensed(t if i == n else self._stamp(i)), ref)
        self._coded = (n, ref)
        return ref.copy()

    def _stamp(self, index: int) -> float:
        """The stamp of frame ``index`` (past the clip's end, where a rebuilt GOP may reach, the nominal one)."""
        return float(self._stamps[index]) if index < len(self._stamps) else (index + 0.15) / self.clip.fps

    def _sensed(self, t: float) -> np.ndarray:
        """The sensor's picture at ``t`` before coding: the scene under the drifting, flickering light."""
        amp, drift, ph = self.light
        radiance = self._radiance(t) * np.float32(1.0 + amp * np.sin(2 * np.pi * drift * t + ph))
        radiance = self.camera.optics(radiance, t, self.clip.fps)
        return self.camera.sense(radiance, np.random.default_rng([self.clip.seed, int(round(t * 1000))]))

    def _sway(self, rng: np.random.Generator, amp: float) -> dict:
        """A rocking-like periodic motion (unit amplitude x ``amp``) for the non-rigid families."""
        near = rng.uniform() < 0.35
        f = self.rate_bpm / 60.0 * float(rng.uniform(0.75, 1.3)) if near else float(rng.uniform(0.1, 1.2))
        return {"kind": "rocking", "f": f, "amp": amp, "dir": float(rng.uniform(-0.6, 0.6)),
                "rot": float(rng.uniform(0.0, 0.03)), "rot_lag": float(rng.uniform(-1.0, 1.0)), "start": 0.0,
                "end": self.clip.duration_s + 1.0, "phase": float(rng.uniform(0, 2 * np.pi)),
                "am": float(rng.uniform(0.0, 0.5)), "am_f": float(rng.uniform(0.03, 0.2)),
                "am_phase": float(rng.uniform(0, 2 * np.pi)), "fm": float(rng.uniform(0.0, 0.1)),
                "fm_f": float(rng.uniform(0.02, 0.1)), "h2": float(rng.uniform(0.0, 0.4)),
                "h3": float(rng.uniform(0.0, 0.3)), "h_phase": rng.uniform(0, 2 * np.pi, 2).tolist()}

    def _nonrigid(self, rng: np.random.Generator, body: tuple[float, float, float, float]) -> dict:
        """The parameters of a non-rigid family; ``body`` is the body ellipse (centre x, y and half-axes, px)."""
        family, s = self.clip.family, self.scale
        h, w = self.clip.height, self.clip.width
        cx, cy, ax, ay = body
        if family == "roll":
            return {"sway": self._sway(rng, float(rng.uniform(0.12, 0.4))), "axis": (cx, cy), "half": ax,
                    "depth": float(rng.uniform(0.45, 0.8)), "distance": float(rng.uniform(2.5, 7.0)),
                    "light": float(rng.uniform(-0.9, 0.9)), "ambient": float(rng.uniform(0.3, 0.6))}
        if family == "hips":
            return {"sway": self._sway(rng, float(rng.uniform(0.04, 0.12))),
                    "hip": (cx + float(rng.uniform(-0.2, 0.2)) * ax, h * float(rng.uniform(0.72, 0.92))),
                    "band": h * float(rng.uniform(0.05, 0.15))}
        if family == "camsway":
            sway = self._sway(rng, float(rng.uniform(3.0, 8.0)) * s)
            return {"sway": sway, "far": float(rng.uniform(0.55, 0.9)), "bob": float(rng.uniform(0.01, 0.04)),
                    "bob_lag": float(rng.uniform(-1.5, 1.5)), "centre": (w * rng.uniform(0.3, 0.7), h * rng.uniform(0.3, 0.7)),
                    "turn": float(rng.uniform(0.0, 0.02))}
        sway = self._sway(rng, float(rng.uniform(1.5, 5.0)) * s)
        return {"sway": sway, "exposure": float(rng.uniform(0.03, 0.1)), "shade": float(rng.uniform(0.05, 0.2)),
                "shade_lag": float(rng.uniform(-1.0, 1.0)), "axis": (cx, cy), "half": ax}

    def _wave(self, t: float, lag: float = 0.0) -> float:
        """The non-rigid family's sway in about [-1, 1] at ``t`` (the rocking waveform, shifted by ``lag`` rad)."""
        m = self.motion
        ramp = 1.0 + m["am"] * np.sin(2 * np.pi * m["am_f"] * t + m["am_phase"])
        theta = 2 * np.pi * m["f"] * t + m["phase"] + lag
        theta += m["fm"] * m["f"] / m["fm_f"] * np.sin(2 * np.pi * m["fm_f"] * t)
        h2, h3, (p2, p3) = m["h2"], m["h3"], m["h_phase"]
        return float(ramp * (np.sin(theta) + h2 * np.sin(2 * theta + p2) + h3 * np.sin(3 * theta + p3)) / (1 + h2 + h3))

    def _motion(self, rng: np.random.Generator, clip: DevClip) -> dict:
        s = self.scale
        if clip.family in ("rocking", "turned", "hardrock"):
            whole = rng.uniform() < 0.7
            start = 0.0 if whole else float(rng.uniform(1.0, 0.5 * clip.duration_s))
            length = clip.duration_s + 1.0 if whole else float(rng.uniform(4.0, 10.0))
            near = rng.uniform() < 0.35  # rocking near the breath: the rate alone cannot tell them apart
            f = (self.rate_bpm / 60.0 * float(rng.uniform(0.75, 1.3)) if near else float(rng.uniform(0.1, 1.2)))
            return {"kind": "rocking", "f": f, "amp": float(rng.uniform(4.0, 10.0)) * s,
                    "dir": float(rng.uniform(-0.6, 0.6)), "rot": float(rng.uniform(0.0, 0.05)),
                    "rot_lag": float(rng.uniform(-1.0, 1.0)),  # the rotation leads or lags the translation
                    "start": start, "end": start + length, "phase": float(rng.uniform(0, 2 * np.pi)),
                    # amplitude that waxes and wanes, a wandering frequency, and a non-sinusoidal sway
                    "am": float(rng.uniform(0.0, 0.7)), "am_f": float(rng.uniform(0.03, 0.2)),
                    "am_phase": float(rng.uniform(0, 2 * np.pi)), "fm": float(rng.uniform(0.0, 0.15)),
                    "fm_f": float(rng.uniform(0.02, 0.1)), "h2": float(rng.uniform(0.0, 0.5)),
                    "h3": float(rng.uniform(0.0, 0.4)), "h_phase": rng.uniform(0, 2 * np.pi, 2).tolist()}
        if clip.family == "shift":
            return {"kind": "shift", "start": float(rng.uniform(0.3, 0.7)) * clip.duration_s,
                    "length": float(rng.uniform(0.6, 1.4)), "dx": float(rng.uniform(-25, 25)) * s,
                    "dy": float(rng.uniform(-12, 12)) * s, "rot": float(rng.uniform(-0.04, 0.04))}
        return {"kind": "none"}

    def rigid(self, t: float) -> tuple[float, float, float]:
        """The body's rigid motion at ``t``: (dx, dy) output pixels and a rotation (rad) about the pivot."""
        m = self.motion
        if self.nonrigid and self.clip.family != "pulse":
            return 0.0, 0.0, 0.0
        if m["kind"] == "rocking" and m["start"] <= t <= m["end"]:
            ramp = min(1.0, (t - m["start"]) / 0.8, (m["end"] - t) / 0.8) if m["start"] > 0 else 1.0
            ramp *= 1.0 + m["am"] * np.sin(2 * np.pi * m["am_f"] * t + m["am_phase"])
            theta = 2 * np.pi * m["f"] * t + m["phase"]
            theta += m["fm"] * m["f"] / m["fm_f"] * np.sin(2 * np.pi * m["fm_f"] * t)  # +-fm relative drift
            h2, h3, (p2, p3) = m["h2"], m["h3"], m["h_phase"]
            norm = 1.0 / (1.0 + h2 + h3)
            wave = ramp * norm * (np.sin(theta) + h2 * np.sin(2 * theta + p2) + h3 * np.sin(3 * theta + p3))
            turn = ramp * norm * (np.sin(theta + m["rot_lag"]) + h2 * np.sin(2 * theta + m["rot_lag"] + p2))
            return (m["amp"] * wave * np.cos(m["dir"]), m["amp"] * wave * np.sin(m["dir"]), m["rot"] * turn)
        if m["kind"] == "shift":
            u = float(np.clip((t - m["start"]) / m["length"], 0.0, 1.0))
            e = 0.5 * (1.0 - np.cos(np.pi * u))
            return m["dx"] * e, m["dy"] * e, m["rot"] * e
        return 0.0, 0.0, 0.0

    def frame(self, t: float) -> np.ndarray:
        """The BGR uint8 frame at ``t``."""
        if self.camera is not None:
            return self._hard_frame(t)
        out = self._radiance(t)
        amp, drift, ph = self.light
        gain = np.float32(1.0 + amp * np.sin(2 * np.pi * drift * t + ph))
        if self.clip.family == "pulse":  # auto-exposure hunting with the motion
            gain *= np.float32(1.0 + self.nonrigid["exposure"] * self._wave(t))
        noise = np.random.default_rng([self.clip.seed, int(round(t * 1000))]).standard_normal(out.shape, np.float32)
        out = out * gain + noise * np.float32(self.noise)
        img = np.clip(out, 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), self.jpeg])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else img

    def _radiance(self, t: float, wave: float | None = None) -> np.ndarray:
        """The scene at ``t`` before lighting, noise and coding (float BGR); ``wave`` overrides the breath's."""
        h, w = self.clip.height, self.clip.width
        sx = self.shake_px * float(np.sum(np.sin(2 * np.pi * self.shake_f[0] * t + self.shake_p[0]))) / 2.0
        sy = self.shake_px * float(np.sum(np.sin(2 * np.pi * self.shake_f[1] * t + self.shake_p[1]))) / 2.0
        # output pixel -> scene pixel (undo the camera shake), then scene -> body (undo the rigid motion)
        dx, dy, rot = (np.float32(v) for v in self.rigid(t))
        if self.frame_sway:
            sx, sy, dx, dy = sx + dx, sy + dy, np.float32(0.0), np.float32(0.0)
        x, y = self.xx - sx, self.yy - sy
        shade = None
        if self.clip.family == "camsway":
            fx, fy, x, y = self._camera_sway(t, x, y)
            floor = cv2.remap(self.floor, fx, fy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        else:
            floor = cv2.remap(self.floor, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if self.clip.family == "roll":
            bx, by, shade = self._roll(t, x, y)
        elif self.clip.family == "hips":
            bx, by = self._hips(t, x, y)
        else:
            px, py = np.float32(self.pivot[0]), np.float32(self.pivot[1])
            c, s = np.float32(np.cos(-rot)), np.float32(np.sin(-rot))
            ux, uy = x - dx - px, y - dy - py
            bx, by = c * ux - s * uy + px, s * ux + c * uy + py
        wave = np.float32(self.breaths.wave(t) if wave is None else wave)
        if self.breath_px > 0.0:  # the chest rises (up in the image) and swells around its centre
            cx, cy = np.float32(self.chest[0]), np.float32(self.chest[1])
            g = np.exp(((bx - cx) ** 2 + (by - cy) ** 2) * np.float32(-0.5 / self.chest_sigma ** 2)) * wave
            lift, swell = g * np.float32(self.breath_px), g * np.float32(self.swell)
            bx, by = bx - swell * (bx - cx), by + lift - swell * (by - cy)
        bx, by = (bx + self.pad).astype(np.float32), (by + self.pad).astype(np.float32)
        body = cv2.remap(self.body, bx, by, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        alpha = cv2.remap(self.mask, bx, by, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)[..., None]
        if shade is not None:
            body = body * shade[None, :, None]
        if self.clip.family == "pulse":  # the light across the body brightens and darkens with the sway
            m = self.nonrigid
            gradient = (self.xx[0] - np.float32(m["axis"][0])) / np.float32(m["half"])
            body = body * (1.0 + np.float32(m["shade"] * self._wave(t, m["shade_lag"])) * gradient)[None, :, None]
        return floor + alpha * (body - floor)

    def _roll(self, t: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Output pixels -> body texture for a torso rolling about its long (vertical) axis, and the shading.

        The torso is an elliptic cylinder (half-width ``half``, half-depth ``depth`` x that) seen by a pinhole
        camera ``distance`` half-widths away: each image column sees the surface point nearest the camera, at
        a surface angle whose arc maps to the body texture; nearer surface is magnified (rows too).
        """
        m = self.nonrigid
        phi = m["sway"]["amp"] * self._wave(t)
        a = m["half"]
        b = m["depth"] * a
        d = m["distance"] * a
        axis_x, axis_y = m["axis"]
        s = np.linspace(-np.pi, np.pi, 1441)
        xw = a * np.sin(s) * np.cos(phi) + b * np.cos(s) * np.sin(phi)
        zw = -a * np.sin(s) * np.sin(phi) + b * np.cos(s) * np.cos(phi)
        nx = b * np.sin(s) * np.cos(phi) + a * np.cos(s) * np.sin(phi)
        nz = -b * np.sin(s) * np.sin(phi) + a * np.cos(s) * np.cos(phi)
        mag = (d - b) / (d - zw)  # 1 at the front of the unrolled torso
        ximg = xw * mag
        visible = nz > 0
        order = np.argsort(ximg[visible])
        cols = x[0] - axis_x
        sv, xv, mv = s[visible][order], ximg[visible][order], mag[visible][order]
        s_col = np.interp(cols, xv, sv)
        inside = (cols >= xv[0]) & (cols <= xv[-1])
        mag_col = np.interp(cols, xv, mv)
        norm = np.hypot(nx, nz)
        light = np.interp(cols, xv, ((nx * np.sin(m["light"]) + nz * np.cos(m["light"])) / norm)[visible][order])
        shade = m["ambient"] + (1.0 - m["ambient"]) * np.maximum(light, 0.0)
        shade = np.where(inside, shade / (m["ambient"] + (1.0 - m["ambient"]) * np.cos(m["light"])), 1.0)
        bx_col = np.where(inside, axis_x + a * s_col / (0.5 * np.pi), -1e4).astype(np.float32)
        bx = np.broadcast_to(bx_col[None, :], x.shape) + (x - x[0][None, :])  # the camera's shake moves it too
        by = axis_y + (y - axis_y) / mag_col[None, :].astype(np.float32)
        return bx.astype(np.float32), by.astype(np.float32), shade.astype(np.float32)

    def _hips(self, t: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Output pixels -> body texture when the upper body turns about the hips and the legs stay."""
        m = self.nonrigid
        hx, hy = m["hip"]
        weight = np.clip((hy - y) / m["band"] + 0.5, 0.0, 1.0)  # 1 above the hips, 0 below
        angle = -m["sway"]["amp"] * self._wave(t) * weight
        c, s = np.cos(angle), np.sin(angle)
        ux, uy = x - hx, y - hy
        return (c * ux - s * uy + hx).astype(np.float32), (s * ux + c * uy + hy).astype(np.float32)

    def _camera_sway(self, t: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        """(floor x, floor y, scene x, scene y) when the camera sways: the near body moves and scales more than
        the far floor (parallax: image motion goes as one over depth); a turn moves both alike."""
        m = self.nonrigid
        wave = self._wave(t)
        amp, direction = m["sway"]["amp"] * wave, m["sway"]["dir"]
        tx, ty = amp * np.cos(direction), amp * np.sin(direction)
        bob = m["bob"] * self._wave(t, m["bob_lag"])
        turn = m["turn"] * wave
        ccx, ccy = m["centre"]
        c, s = np.cos(-turn), np.sin(-turn)
        ux, uy = x - ccx, y - ccy
        ux, uy = c * ux - s * uy, s * ux + c * uy

        def view(k: float) -> tuple[np.ndarray, np.ndarray]:
            scale = 1.0 + k * bob
            return ((ux / scale - k * tx + ccx).astype(np.float32), (uy / scale - k * ty + ccy).astype(np.float32))

        fx, fy = view(m["far"])
        bx, by = view(1.0)
        return fx, fy, bx, by

    def stamps(self) -> np.ndarray:
        """Frame stamps with a little jitter, as a real camera's."""
        clip = self.clip
        n = int(clip.duration_s * clip.fps)
        jitter = np.random.default_rng([clip.seed, 5]).uniform(-0.1, 0.1, n) / clip.fps
        return np.arange(n) / clip.fps + jitter + 0.15 / clip.fps

    def truth(self, stamps: np.ndarray) -> dict:
        """What a correct answer is: the mean rate (None without breathing), arrhythmic, apnoea, distress."""
        if self.close_up or self.observer_snr < ROSE_SNR:  # nothing breathes, or nothing can see it breathe
            return {"rate": None, "arrhythmic": None, "apnoea": None, "distress": None}
        rate = self.breaths.mean_rate_bpm(float(stamps[0]), float(stamps[-1]))
        irregular = self.clip.family in ARRHYTHMIC_FAMILIES
        return {"rate": rate, "arrhythmic": irregular, "apnoea": self.clip.family == "apnoea",
                "distress": 1 if irregular or not 10.0 <= rate <= 30.0 else 0}
