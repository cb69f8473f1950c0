"""Respiration rate and breathing rhythm from a chest video: the robust default and the thesis' Algorithm 1.

``method="robust"`` keeps the thesis' idea — dense Farneback flow, a spectrum per image location, a mask of
the locations that breathe and a vote — and fixes what the thesis names as its limits:

* resolution: a Lomb–Scargle power on a fine frequency grid plus a parabolic peak, not an FFT bin centre,
  so a 12 s window still lands within ±3 BPM;
* body motion: large-motion spans found on a coarse Laplacian level are removed from the fine-level signal
  (Lomb–Scargle accepts the gaps) and reported;
* whole-window body motion (rocking, sway): the cells' velocities are also kept decimated
  (``cell_store``); the body layer is segmented from the static floor and its rigid motion fitted on the
  body cells only (``body_layer``). When the winning rate is that rigid sideways motion (or the layer's rigid
  motion in any direction and the direct vote cannot answer), the body cells' residual, projected off what
  the body's displacement explains (``displacement_basis``), votes again: inside the band the body's motion
  occupies (``rocking_band``) only where the residual is concentrated in the middle of the layer (a breath),
  away from it otherwise;
* confidence: one product of terms that say how separable and dominant the breathing is: the share of the
  voting cells' in-band spectral energy at the winning rate, how many voters agree on it, how many voted,
  how much of the window survived, how small the motion every cell shares is against the voters' (a large
  common motion leaves flow artefacts that vote; on a residual projected off the body's displacement, which
  removes them, only the common motion at the rate counts), and how little of the body layer's energy at the rate is
  rigid sway. Below ``flag_confidence`` neither a rate nor a rhythm flag is returned, below
  ``min_confidence`` no rate, with the reason;
* irregular rhythm: breaths are counted on the voters' waveform (``breath_count``, a rise and a fall each
  beyond a share of the median breath's swing). When that waveform is one coherent motion of the voters, the
  breath periods' spread or a pause flags the rhythm and a long pause is an apnoea (its spans reported);
  otherwise the short-time spectra's verdict stands. An arrhythmic or apnoeic window reports the counted
  mean rate (what the scorer's average compares against), not the spectral peak;
* memory: frames are consumed as they arrive. The flow of each frame is pooled into cells (and the camera's
  common translation removed), then folded into running spectral sums; only a ring of short time blocks is
  kept for the rhythm analysis, so memory does not grow with the window length.

The flow components (u, v) are used instead of the thesis' angle atan2(v, u): the angle wraps at ±π for
left/right motion and is pure noise where there is no motion, while normalising each cell's spectrum by
its in-band energy keeps the angle's insensitivity to motion amplitude.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from hardware.frames import CameraFrame
from skills.outcome import SkillOutcome
from skills.physiology.arrhythmia import (ArrhythmiaParams, RhythmVerdict, SegmentSpectrum, cell_power, judge_rhythm,
                                          segment_spectrum)
from skills.physiology.body_layer import BodyLayerParams, BodyMotion, separate_body_motion, slow_hz
from skills.physiology.breath_count import BreathCount, BreathCountParams, count_breaths
from skills.physiology.breathing_spectrum import SpectralSums, parabolic_peak
from skills.physiology.cell_store import CellStore
from skills.physiology.displacement_basis import project_off_displacement
from skills.physiology.motion_extent import rate_extent, rate_pattern
from skills.physiology.motion_separation import LargeMotionDetector, MotionSeparationParams, merge_spans
from skills.physiology.respiration_common import FarnebackParams, FrameChecks, RespirationResult, Roi, prepare_gray
from skills.physiology.rocking_band import intermodulation_ratio, is_flank, rocking_band
from skills.physiology.respiration_thesis import ThesisEstimator, ThesisParams

METHODS = ("robust", "thesis")
NORMAL_RR_BPM = (10.0, 30.0)


@dataclass(frozen=True)
class RobustParams:
    """Settings of the robust estimator (defaults tuned on ``bench/respiration_eval.py``'s clips).

    ``cells_across``: flow is averaged over a fixed grid of cells this many wide (rows follow the aspect), so
    the spectral state does not grow with the resolution. ``freq_step_bpm``: spacing of the
    trial rates in [rr_min, rr_max]. Mask: a cell votes when its dominant rate is inside the band and the
    share of its in-band energy at that rate is at least the ``percentile``-th over cells and
    ``min_peak_share``.
    ``agree_bpm``: a voter agrees with the winning rate within this distance. One confidence (a product of
    terms in [0, 1], each saying how separable and dominant the breathing is) gates everything:
    ``min_confidence`` for a rate, ``flag_confidence`` for the arrhythmic and apnoea flags (a flag needs the
    breathing waveform, not a point estimate, so it is judged a little lower). ``common_ratio_scale``: the
    ratio of the in-band motion every cell shares to the voters' energy at the rate that halves the
    confidence; ``sway_free`` / ``sway_max``: the share of the body layer's energy at the rate that is rigid
    sway at which the confidence starts to fall and reaches 0. ``extent_free`` / ``extent_max``: the share of
    the cells that move at the rate (at least ``extent_level`` of the strongest cells' energy there,
    ``motion_extent``) at which the confidence starts to fall and reaches 0: a breath moves the chest, about a
    tenth of the cells; rocking, rolling or a swaying camera move the body or the frame, whatever the
    direction. The share is discounted by how much of the moving cells' energy one isotropic expansion
    explains, reaching none at ``expansion_scale``: the simulator's chest filling the frame moves 0.25-0.65 of
    the cells but swells (0.024-0.065 of their energy), rocking does not (under 0.015 on the dev generator).
    ``min_survival`` the share of the window that must survive motion removal.
    """

    analysis_width: int = 160
    rr_min_bpm: float = 5.0
    rr_max_bpm: float = 60.0
    freq_step_bpm: float = 0.5
    cells_across: int = 20
    percentile: float = 80.0
    min_peak_share: float = 0.1
    agree_bpm: float = 2.0
    min_confidence: float = 0.3
    min_survival: float = 0.3
    min_duration_s: float = 5.0
    max_gap_s: float = 1.0
    batch: int = 32
    farneback: FarnebackParams = field(default_factory=FarnebackParams)
    motion: MotionSeparationParams = field(default_factory=MotionSeparationParams)
    rhythm: ArrhythmiaParams = field(default_factory=ArrhythmiaParams)
    body: BodyLayerParams = field(default_factory=BodyLayerParams)
    count: BreathCountParams = field(default_factory=BreathCountParams)
    flag_confidence: float = 0.2
    common_ratio_scale: float = 20.0
    sway_free: float = 0.2
    sway_max: float = 0.6
    extent_level: float = 0.5
    extent_free: float = 0.2
    extent_max: float = 0.4
    expansion_scale: float = 0.04
    store_bin_s: float = 0.2

    def __post_init__(self) -> None:
        if not 0.0 < self.rr_min_bpm < self.rr_max_bpm:
            raise ValueError(f"need 0 < rr_min_bpm < rr_max_bpm, got {self.rr_min_bpm}, {self.rr_max_bpm}")
        if self.analysis_width < 32 or not 2 <= self.cells_across <= self.analysis_width // 2:
            raise ValueError("analysis_width must be >= 32 and cells_across in [2, analysis_width / 2]")

    @property
    def freqs_bpm(self) -> np.ndarray:
        """The trial rates in BPM."""
        n = int(round((self.rr_max_bpm - self.rr_min_bpm) / self.freq_step_bpm)) + 1
        return np.linspace(self.rr_min_bpm, self.rr_max_bpm, n)


class RespirationEstimator:
    """The robust estimator, fed one frame at a time; ``result()`` may be asked at any point.

    Memory is bounded by (cells x trial rates) x (a ring of rhythm blocks), whatever the window length or
    the input resolution, so a chest window can also stop early once ``result()`` is stable.
    """

    method = "robust"

    def __init__(self, params: RobustParams | None = None, *, roi: Roi | None = None) -> None:
        self.params = params or RobustParams()
        self.roi = roi
        p = self.params
        self.checks = FrameChecks(min_duration_s=p.min_duration_s)
        self._freqs = p.freqs_bpm
        self._omega = 2 * np.pi * self._freqs / 60.0
        self._prev: np.ndarray | None = None
        self._prev_stamp = 0.0
        self._t0: float | None = None
        self._grid: tuple[int, int] | None = None
        self._detector: LargeMotionDetector | None = None
        self._pending: deque[tuple[float, np.ndarray, float]] = deque()  # (tau, cell values, motion score)
        self._recent: deque[tuple[float, float]] = deque()  # (tau, motion score) of committed pairs in the guard
        self._batch_t: list[float] = []
        self._batch_y: list[np.ndarray] = []
        self._total: SpectralSums | None = None
        self._block: SpectralSums | None = None
        self._block_index = 0
        self._ring_len = max(int(round(s / p.rhythm.hop_s)) for s in p.rhythm.segment_s)
        self._ring: deque[SpectralSums] = deque(maxlen=self._ring_len)
        self._segment_sums: dict[float, SpectralSums] = {}
        self._segments: dict[float, list[SegmentSpectrum]] = {s: [] for s in p.rhythm.segment_s}
        self._removed: list[float] = []
        self._dt_sum = 0.0
        self._pairs = 0
        self._store: CellStore | None = None
        self._cell_xy = np.empty((0, 2))

    # ------------------------------------------------------------------ streaming
    def push(self, stamp: float, image: np.ndarray) -> None:
        """Consume one frame: flow from the previous frame, large-motion test, fold into the sums."""
        p = self.params
        gray = prepare_gray(image, width=p.analysis_width, roi=self.roi)
        if not self.checks.accept(stamp, gray, self._prev):
            return
        prev, prev_stamp = self._prev, self._prev_stamp
        self._prev, self._prev_stamp = gray, stamp
        if self._t0 is None:
            self._start(gray, stamp)
        assert self._detector is not None
        dt = stamp - prev_stamp
        if prev is None or prev.shape != gray.shape or dt > p.max_gap_s:
            self._detector.reset(gray)
            return
        score = self._detector.score(gray, dt)
        assert score is not None
        flow = p.farneback.flow(prev, gray)
        gh, gw = self._grid
        cells = cv2.resize(flow, (gw, gh), interpolation=cv2.INTER_AREA).reshape(-1, 2) / dt  # velocity, px/s
        self._fold(stamp, prev_stamp, cells, score)

    def _fold(self, stamp: float, prev_stamp: float, cells: np.ndarray, score: float) -> None:
        """Fold one frame pair's cell velocities and large-motion score into the state (after the flow)."""
        tau = 0.5 * (stamp + prev_stamp) - self._t0
        self._store.add(tau, cells)
        cells = cells - column_median(cells)  # the camera's common translation (shake)
        values = np.concatenate([cells[:, 0], cells[:, 1]])
        self._dt_sum += stamp - prev_stamp
        self._pairs += 1
        self._pending.append((tau, values, score))
        guard = self.params.motion.guard_s
        while self._pending and self._pending[0][0] < tau - guard and self._detector.ready:
            entry = self._pending.popleft()
            self._commit(entry[0], entry[1], self._is_dropped(entry[0], entry[2], self._detector.threshold()))
            self._recent.append((entry[0], entry[2]))
            while self._recent and self._recent[0][0] < entry[0] - guard:
                self._recent.popleft()

    def _is_dropped(self, tau: float, score: float, threshold: float) -> bool:
        """A frame pair is dropped when it, or any pair within the guard of it, is large motion."""
        guard = self.params.motion.guard_s
        near = [score] + [s for t, s in self._recent if t >= tau - guard]
        near += [s for t, _, s in self._pending if t <= tau + guard]
        return max(near, default=0.0) > threshold

    def _start(self, gray: np.ndarray, stamp: float) -> None:
        p = self.params
        self._t0 = stamp
        h, w = gray.shape
        self._grid = (max(2, round(p.cells_across * h / w)), p.cells_across)
        n_signals = 2 * self._grid[0] * self._grid[1]
        self._total = SpectralSums(self._omega, n_signals)
        self._block = SpectralSums(self._omega, n_signals)
        self._segment_sums = {length: SpectralSums(self._omega, n_signals) for length in p.rhythm.segment_s}
        self._detector = LargeMotionDetector(p.motion, w)
        self._detector.reset(gray)
        gh, gw = self._grid
        self._store = CellStore(gh * gw, bin_s=p.store_bin_s)
        ys, xs = np.mgrid[0:gh, 0:gw]
        self._cell_xy = np.column_stack([(xs.ravel() + 0.5) * w / gw, (ys.ravel() + 0.5) * h / gh])

    def _commit(self, tau: float, values: np.ndarray, dropped: bool) -> None:
        if dropped:
            self._removed.append(tau)
            return
        index = int(tau // self.params.rhythm.hop_s)
        while index > self._block_index:
            self._close_block()
        self._batch_t.append(tau)
        self._batch_y.append(values)
        if len(self._batch_t) >= self.params.batch:
            self._flush()

    def _flush(self) -> None:
        if self._batch_t:
            self._block.add(np.asarray(self._batch_t), np.stack(self._batch_y))
            self._batch_t, self._batch_y = [], []

    def _close_block(self) -> None:
        """Finish the current time block: add it to the total and analyse every segment that ends here.

        Each segment length keeps a running sum: the new block is added, the block leaving it subtracted.
        """
        self._flush()
        block = self._block
        self._total += block
        hop = self.params.rhythm.hop_s
        fps = self._pairs / max(self._dt_sum, 1e-6)
        end = (self._block_index + 1) * hop
        for length, seg in self._segment_sums.items():
            m = int(round(length / hop))
            seg += block
            if len(self._ring) >= m:
                seg -= self._ring[-m]
            if len(self._ring) + 1 >= m and seg.count:
                coverage = min(1.0, seg.count / max(fps * m * hop, 1.0))
                self._segments[length].append(segment_spectrum(seg, self._freqs, centre_s=end - 0.5 * m * hop,
                                                               length_s=m * hop, coverage=coverage))
        self._ring.append(block)
        self._block_index += 1
        self._block = SpectralSums(self._omega, block.n_signals)

    # ------------------------------------------------------------------ estimate
    def result(self) -> RespirationResult:
        """The estimate from everything pushed so far (pending frames included; the stream is not altered)."""
        p = self.params
        problem = self.checks.problem()
        if problem is None and (self._total is None or self._pairs == 0):
            problem = "no consecutive frame pairs to compute flow on"
        if problem is not None:
            return self._null(problem, (), {})
        total, removed = self._snapshot()
        survival = total.count / max(total.count + len(removed), 1)
        kept_s = total.count * self._mean_dt
        spans = tuple((round(a - 0.5 * self._mean_dt, 3), round(b + 0.5 * self._mean_dt, 3))
                      for a, b in merge_spans(removed, gap_s=2.5 * self._mean_dt))
        diagnostics: dict[str, Any] = {"survival": round(survival, 3), "kept_s": round(kept_s, 2),
                                       "frames": self.checks.frames}
        if kept_s < p.min_duration_s or survival < p.min_survival:
            return self._null(f"large body motion: only {kept_s:.1f} s ({100 * survival:.0f} %) of the window "
                              f"is still enough to measure", spans, diagnostics)
        explained, variance = cell_power(total)
        if variance.max() <= 1e-9:
            return self._null("no motion at all in the window (static scene)", spans, diagnostics)
        vote = self._vote(explained, variance, kept_s, survival)
        if vote is None:
            mask_n = int(self._vote_mask(explained, variance, kept_s)[0].sum())
            return self._null(f"only {mask_n} image cells show periodic motion in the breathing band",
                              spans, diagnostics)
        rr, mask, j, terms = vote
        diagnostics.update({"voting_cells": int(mask.sum()), "cells": int(len(mask)), "raw_rr_bpm": round(rr, 2)})
        times, velocities = self._store.signals(removed)
        motion = separate_body_motion(times, velocities, self._cell_xy, self._omega, p.body)
        at_rate = motion.at(j) if motion is not None else None
        if at_rate is not None:
            diagnostics["body_motion"] = {"body_cells": int(motion.body.sum()),
                                          "rigid_share_at_rate": round(at_rate.rigid_share, 3),
                                          "sideways_share_at_rate": round(at_rate.sideways_share, 3),
                                          "shared_at_rate": round(at_rate.shared, 3),
                                          "sway_share_at_rate": round(float(motion.sway_share(p.body)[j]), 3)}
        if at_rate is not None and at_rate.is_body_motion(p.body):
            return self._separated(motion, times, velocities, rr, kept_s, survival, spans, diagnostics)
        shake_free = velocities - column_median(np.moveaxis(np.nan_to_num(velocities), 1, 0))[:, None, :]
        sway = None if motion is None else float(motion.sway_share(p.body)[j])
        terms.update(self._separation_terms(times, velocities, shake_free[:, mask], j, rr, sway, diagnostics))
        verdict = judge_rhythm(self._segments, mask, rr, p.rhythm)
        count = count_breaths(shake_free[:, mask], self._store.bin_s, p.count, rr)
        direct = self._finish(rr, terms, verdict, count, spans, diagnostics)
        # a rate the layer's far parts share rigidly, not sideways (a rocking vertical in the image, a frame that
        # sways with the body): withheld here, so separating it can only answer what would go unanswered. The
        # sideways test keeps a chest whose breath lifts the whole layer out of the projection, not this
        if direct.rr_bpm is None and at_rate is not None and at_rate.rigid_share >= p.body.rigid_share \
                and at_rate.shared >= p.body.min_shared:
            direct_why = {"rr_bpm": round(rr, 2), "reason": direct.reason, "rate_extent": diagnostics["rate_extent"]}
            separated = self._separated(motion, times, velocities, rr, kept_s, survival, spans,
                                        {**diagnostics, "body_motion": dict(diagnostics["body_motion"]),
                                         "direct": direct_why})
            if separated.rr_bpm is not None:
                return separated
        return direct

    def _sway_term(self, sway_share: float) -> float:
        """1 while rigid sway (sideways translation, rotation) is at most ``sway_free`` of the body layer's energy
        at the rate, falling linearly to 0 at ``sway_max``: a rate the body sways at is not separable breathing."""
        p = self.params
        return float(np.clip((p.sway_max - sway_share) / (p.sway_max - p.sway_free), 0.0, 1.0))

    def _common_ratio(self, times: np.ndarray, velocities: np.ndarray, voters: np.ndarray, j: int,
                      at_rate_only: bool = False) -> float:
        """In-band energy of the motion every cell shares (camera shake, a swaying scene, a body filling the
        frame) over the mean voter's energy at the rate: flow is not linear, so a large common motion leaves
        artefacts behind that vote. ``times`` (T,) and ``velocities`` (T, cells, 2) as stored, ``voters`` (T, voters, 2) the
        voters' signals the rate was voted on; NaN marks removed bins.

        The artefacts are where the motion is: a function of the displacement, at the common motion's rates, its
        harmonics and intermodulations anywhere in the band, so its peak in the band counts. ``at_rate_only``:
        the voters were projected off the body's displacement (``displacement_basis``), which removes exactly
        those position-borne traces, and the body's band was masked; what can still vote is the common motion at
        the voted rate itself, so only its energy there counts (dev, a swaying camera and a swaying scene:
        with the breath rendered off, the projected residual at the true rate is 1/10-1/30 of the breath's,
        while the common motion's band peak, at the sway's rate, is 40-80 times its energy at the breath's)."""
        kept = ~np.isnan(velocities).any(axis=(1, 2)) & ~np.isnan(voters).any(axis=(1, 2))
        if kept.sum() < 10 or voters.shape[1] == 0:
            return 0.0
        common = column_median(np.moveaxis(velocities[kept], 1, 0))  # (T, 2)
        signals = np.column_stack([common, voters[kept].reshape(int(kept.sum()), -1)]).astype(np.float64)
        sums = SpectralSums(self._omega, signals.shape[1])
        sums.add(times[kept], signals)
        explained, _ = sums.power()
        common_energy = explained[0] + explained[1]
        band_common = float(common_energy[j] if at_rate_only else common_energy.max())
        at_rate = float(explained[2:, j].sum()) / voters.shape[1]
        return band_common / max(at_rate, 1e-12)

    def _separation_terms(self, times: np.ndarray, velocities: np.ndarray, voters: np.ndarray, j: int, rr: float,
                          sway_share: float | None, diagnostics: dict[str, Any],
                          projected: bool = False) -> dict[str, float]:
        """The confidence terms that say how well the breathing at ``rr`` (trial rate ``j``, voted on ``voters``)
        separates from the nuisance motion: the motion every cell shares (only at the rate when ``projected``:
        the voters were projected off the body's displacement, ``_common_ratio``), the body's rigid sway (when
        a body layer was fitted) and how much of the scene moves at the rate (``motion_extent``)."""
        p = self.params
        common = self._common_ratio(times, velocities, voters, j, at_rate_only=projected)
        extent = rate_extent(rate_pattern(times, velocities, rr / 60.0), self._cell_xy, level=p.extent_level)
        diagnostics["common_motion_ratio"] = round(common, 3)
        diagnostics["rate_extent"] = {"moving_share": round(extent.share, 3), "expansion": round(extent.expansion, 3)}
        terms = {"the motion every cell shares dwarfs the breathing": 1.0 / (1.0 + common / p.common_ratio_scale)}
        if sway_share is not None:
            terms["the body's rigid sway explains the motion at the rate"] = self._sway_term(sway_share)
        carried = extent.sway_share(p.expansion_scale)
        terms["the whole body or scene moves at the rate, not only the chest"] = float(
            np.clip((p.extent_max - carried) / (p.extent_max - p.extent_free), 0.0, 1.0))
        return terms

    def _vote_mask(self, explained: np.ndarray, variance: np.ndarray,
                   kept_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(voting cells, each cell's dominant rate index, each cell's share of in-band energy per rate)."""
        p = self.params
        step_hz = float(self._freqs[1] - self._freqs[0]) / 60.0
        band_energy = explained.sum(axis=1) * step_hz * kept_s  # Parseval: each cell's in-band variance
        share = np.minimum(explained / np.maximum(band_energy[:, None], 1e-12), 1.0)
        idx = np.argmax(share, axis=1)
        peak = share[np.arange(len(idx)), idx]
        gate = max(float(np.percentile(peak, p.percentile)), p.min_peak_share)
        mask = (idx > 0) & (idx < len(self._freqs) - 1) & (peak >= gate) & (variance > 1e-9)
        return mask, idx, share

    def _vote(self, explained: np.ndarray, variance: np.ndarray, kept_s: float,
              survival: float) -> tuple[float, np.ndarray, int, dict[str, float]] | None:
        """The vote: the voters' normalised spectra are averaged and the peak placed between grid rates.

        Returns (rate, voting cells, rate index, confidence terms), or None when fewer than 3 cells vote.
        """
        p = self.params
        mask, idx, share = self._vote_mask(explained, variance, kept_s)
        if mask.sum() < 3:
            return None
        voters = share[mask]
        spectrum = voters.mean(axis=0)
        j = int(np.argmax(spectrum))
        rr = float(self._freqs[0] + parabolic_peak(spectrum, j)[0] * (self._freqs[1] - self._freqs[0]))
        terms = {
            "voters disagree on the rate": float(np.mean(np.abs(self._freqs[idx[mask]] - rr) <= p.agree_bpm)),
            "little of the band's motion energy is at the rate": min(1.0, float(np.median(voters[:, j])) / 0.4),
            "few cells voted": min(1.0, float(mask.sum()) / max(3.0, (1.0 - p.percentile / 100.0) * len(idx))),
            "much of the window was removed": min(1.0, survival / 0.8),
        }
        return rr, mask, j, terms

    def _separated(self, motion: BodyMotion, times: np.ndarray, velocities: np.ndarray, body_rr: float, kept_s: float,
                   survival: float, spans: tuple[tuple[float, float], ...],
                   diagnostics: dict[str, Any]) -> RespirationResult:
        """The winning rate is the body's rigid motion: vote again on the body cells' residual, projected off what
        the body's displacement explains (``displacement_basis``).

        On a rocking body the rigid fit leaves position-borne flow artefacts (the moving edges, the floor covered
        and uncovered) that vote for the rocking's harmonics and sidebands; the projection removes them, whatever
        the rocking's frequency, and keeps a breath at another rate, and most of one inside the rocking's band
        (dev: the chest cells' residual at the true rate 10-400 times what the same clip leaves without its
        breath). So the residual votes first with the band left in: a winner inside the band the body's rigid
        motion occupies or its harmonics is the breath when the residual there is concentrated in the middle
        of the layer (``BodyMotion.concentration``; what the rigid fit leaves of the body's own motion lives at
        its moving edges); otherwise the band is masked from the vote. What it cannot separate is withheld: a
        masked vote's peak that is only the flank of the band (unless the unmasked vote peaks there too), and a
        peak whose intermodulation partner with the rocking (at the rocking's rate minus or plus it) is nearly
        as strong, since either can be the breath.
        A breath inside the band is judged on what the rigid fit leaves of the body (its extent; the projected
        scene still carries the body's motion there), and its waveform beats with that leftover motion, so a
        spread or a pause of its counted breaths does not flag the rhythm.
        Only here, not on every window: when the breath itself moves the body layer (a chest filling it), its
        displacement is the breath and the projection would remove it. The confidence terms are computed on
        the scene projected the same way; the rigid sway term is replaced by the band mask (at a breath apart
        from a strong rocking, the periodogram's leakage of the rocking still reads as sway). With
        ``displacement_order`` < 0 the residual is voted on as fitted, the rigid fit's rates masked and a
        rigid-looking winner withheld. The rhythm is judged from the residual waveform's breath intervals (the
        short-time spectra still hold the rocking).
        """
        p = self.params
        why = (f"body motion: the winning rate {body_rr:.1f} BPM is the body's rigid sideways motion, and no "
               f"breathing separates from it")
        diagnostics["body_motion"]["separated_from_bpm"] = round(body_rr, 2)
        projected = p.body.displacement_order >= 0
        scene = velocities
        if projected:
            bin_s, order = self._store.bin_s, p.body.displacement_order
            scene = project_off_displacement(times, velocities, motion.rigid, bin_s, order, slow_hz(self._omega))
            motion = motion.without_displacement(times, self._omega, bin_s, order)
            near = rocking_band(self._freqs, motion.rigid_energy, kept_s)
        else:
            near = motion.body_rates(p.body)  # every rate where the body's rigid sideways motion dominates
            for k in (0.5, 2.0, 3.0):  # and the harmonics its flow leaves in the residual
                near |= np.abs(self._freqs - k * body_rr) <= p.agree_bpm * max(1.0, k)
        free = self._vote(motion.residual_explained, motion.residual_variance, kept_s, survival) if projected \
            else None  # the residual's vote with the band left in
        breath_in_band = False
        if free is not None:
            in_band, concentration = bool(near[free[2]]), motion.concentration(free[2])
            relative = motion.noise_relative_concentration(free[2])
            diagnostics["body_motion"].update({"unmasked_rr_bpm": round(free[0], 2), "unmasked_in_band": in_band,
                                               "concentration": round(concentration, 3),
                                               "noise_relative_concentration": round(relative, 3)})
            # a rate the body's rigid motion occupies is taken for the breath only when the residual there is
            # central both outright and against the layer's own noise (a noisy plain middle inflates the first)
            breath_in_band = in_band and min(concentration, relative) >= p.body.min_concentration
        if breath_in_band:
            vote = free
        else:
            explained = motion.residual_explained.copy()
            explained[:, near] = 0.0  # what the rigid fit left of the body's own motion is not breathing
            vote = self._vote(explained, motion.residual_variance, kept_s, survival)
        if vote is None:
            return self._null(why, spans, diagnostics)
        rr, mask, j, terms = vote
        at_rate = motion.at(j)
        diagnostics.update({"voting_cells": int(mask.sum()), "raw_rr_bpm": round(rr, 2)})
        residual_relative = motion.noise_relative_concentration(j)
        diagnostics["body_motion"].update({"residual_rr_bpm": round(rr, 2),
                                           "residual_concentration": round(motion.concentration(j), 3),
                                           "residual_noise_relative_concentration": round(residual_relative, 3),
                                           "residual_rigid_share": round(at_rate.rigid_share, 3),
                                           "residual_sway_share": round(float(motion.sway_share(p.body)[j]), 3)})
        if projected:
            unmasked = self._vote_mask(motion.residual_explained, motion.residual_variance, kept_s)[2][mask]
            spectrum = unmasked.mean(axis=0)  # the voters' spectrum with the rocking's band left in
            own_peak = free is not None and abs(free[0] - rr) <= p.agree_bpm  # the unmasked vote peaks here too
            if not own_peak and is_flank(spectrum, j):
                return self._null(why + " (the residual's peak is the flank of the body's band)", spans, diagnostics)
            if residual_relative < p.body.min_concentration:
                # a breath is in the layer's middle, the rigid fit's leftover at its edges: a winner more edge-borne
                # than the layer's own noise is that leftover (beside the band too, where a wandering rocking
                # reaches past its half-power width)
                return self._null(why + " (the residual at the rate lives at the layer's edges, not its middle)",
                                  spans, diagnostics)
            rock_bpm = float(self._freqs[int(np.argmax(motion.rigid_energy))])
            partner = intermodulation_ratio(self._freqs, spectrum, j, rock_bpm, kept_s)
            diagnostics["body_motion"]["intermodulation_ratio"] = round(partner, 3)
            if partner >= p.body.max_intermodulation_ratio:
                return self._null(why + " (the residual's peak and its intermodulation with the body's motion are "
                                        "alike)", spans, diagnostics)
            sway = None
        else:
            if near[j] or int(np.argmin(np.abs(self._freqs - body_rr))) == j or \
                    at_rate.rigid_share > p.body.max_residual_rigid_share:
                return self._null(why, spans, diagnostics)
            sway = float(motion.sway_share(p.body)[j])
        if breath_in_band:  # the projected scene still carries the body's own motion in its band: judge the
            scene = scene.copy()  # extent on what the rigid fit leaves of the body
            scene[:, motion.body] = motion.residual
        terms.update(self._separation_terms(times, scene, motion.residual[:, mask], j, rr, sway, diagnostics,
                                            projected=projected))
        count = count_breaths(motion.residual[:, mask], self._store.bin_s, p.count, rr)
        if breath_in_band and count is not None and (count.irregular or count.pause):
            # in the band, the residual waveform beats with what the rigid fit leaves of the body's motion: the
            # beat spreads the breath intervals, so a spread or a pause is no evidence of an irregular rhythm
            diagnostics["rhythm_count_beats_with_body_motion"] = count.evidence()
            count = None
        return self._finish(rr, terms, None, count, spans, diagnostics)

    def _finish(self, rr: float, terms: dict[str, float], verdict: RhythmVerdict | None, count: BreathCount | None,
                spans: tuple[tuple[float, float], ...], diagnostics: dict[str, Any]) -> RespirationResult:
        """Rate, rhythm and confidence from the vote, the spectral rhythm verdict and the breath count.

        One confidence gates the rate and the flags: below ``flag_confidence`` neither is reported (a clip with
        no separable breathing is not "arrhythmic"), below ``min_confidence`` no rate. The rhythm is judged on
        the breath count when its waveform is clearly breathing (one coherent motion of the voters,
        ``BreathCountParams.min_coherence``): arrhythmic when the breath periods spread or pause or the
        short-time spectra's dominant rate wanders (a slow drift of the rate hardly spreads the periods),
        apnoea when a pause lasts ``apnoea_s`` (the spans are reported) or the short-time spectra's amplitude
        collapses. A counted waveform that is no one motion leaves the rhythm unjudged (None); with too few
        breaths to count, the short-time spectra's verdict stands. When the rhythm is irregular
        or pauses, the rate is the breaths counted over the window (what the scorer's average compares
        against); when the count itself says so, the spectral concentration terms of the confidence give way
        to the waveform's coherence: an irregular breath spreads over many rates by nature, the count does not
        rely on one.
        """
        p = self.params
        diagnostics["rhythm"] = dict(verdict.evidence) if verdict is not None else {}
        clear = count is not None and count.coherence >= p.count.min_coherence
        if count is not None:
            diagnostics["rhythm"]["breath_count"] = count.evidence()
        irregular = clear and (count.irregular or count.pause)
        if irregular:  # the vote's terms that say how concentrated the breathing is at one rate
            concentration = ("voters disagree on the rate", "little of the band's motion energy is at the rate")
            terms = {k: v for k, v in terms.items() if k not in concentration}
            terms["the breathing waveform is not one coherent motion"] = count.coherence
        confidence = float(np.prod(list(terms.values())))
        diagnostics["confidence_terms"] = {k: round(v, 3) for k, v in terms.items()}
        weakest = min(terms, key=terms.__getitem__)
        if confidence < p.flag_confidence:
            reason = f"confidence {confidence:.2f} below {p.flag_confidence:.2f}: {weakest}"
            why = f"no separable breathing waveform to judge the rhythm on ({weakest})"
            return RespirationResult(None, confidence, reason, None, why, None, spans, self.method, diagnostics)
        arrhythmic = verdict.arrhythmic if verdict is not None else None
        apnoea = verdict.apnoea if verdict is not None else None
        rhythm_reason = verdict.reason if verdict is not None else None
        if clear:
            arrhythmic = bool(arrhythmic) or irregular
            apnoea = bool(apnoea) or bool(count.apnoea_spans_s)
            rhythm_reason = None
            diagnostics["apnoea_spans_s"] = [[round(a, 1), round(b, 1)] for a, b in count.apnoea_spans_s]
        elif count is not None:  # the voters' waveform is counted but is no one motion: not clearly breathing
            arrhythmic = apnoea = None
            rhythm_reason = (f"the voters' waveform is not one coherent motion (it explains {count.coherence:.2f} "
                             f"of their motion, below {p.count.min_coherence:.2f}) to judge the rhythm on")
        elif verdict is None:
            rhythm_reason = "too few breaths on the separated waveform to judge the rhythm"
        reason = None
        if arrhythmic or apnoea:
            if clear:
                rr = count.rate_bpm
            else:
                what = "apnoea pauses" if apnoea else "arrhythmic breathing"
                reason = f"{what}: the dominant rhythm ({rr:.1f} BPM) is not the window's mean rate"
        if reason is None and confidence < p.min_confidence:
            reason = f"confidence {confidence:.2f} below {p.min_confidence:.2f}: {weakest}"
        return RespirationResult(rr if reason is None else None, confidence, reason, arrhythmic,
                                 rhythm_reason, apnoea, spans, self.method, diagnostics)

    def _snapshot(self) -> tuple[SpectralSums, list[float]]:
        """The whole-window sums including frames not yet committed, and the removed sample times."""
        total = self._total.copy()
        total += self._block
        threshold = self._detector.threshold()
        removed = list(self._removed)
        tail = list(zip(self._batch_t, self._batch_y))
        for tau, values, score in self._pending:
            if self._is_dropped(tau, score, threshold):
                removed.append(tau)
            else:
                tail.append((tau, values))
        if tail:
            total.add(np.asarray([t for t, _ in tail]), np.stack([y for _, y in tail]))
        return total, removed

    def _null(self, reason: str, spans: tuple[tuple[float, float], ...],
              diagnostics: dict[str, Any]) -> RespirationResult:
        return RespirationResult(None, 0.0, reason, None, reason, None, spans, self.method, diagnostics)

    def state_nbytes(self) -> int:
        """Bytes held by the state: the spectral sums, rhythm blocks and pending frames (fixed for a resolution)
        and the decimated cell store (a few hundred bytes per 0.2 s)."""
        sums = [self._total, self._block, *self._ring, *self._segment_sums.values()]
        pending = sum(values.nbytes for _, values, _ in self._pending) + sum(y.nbytes for y in self._batch_y)
        store = self._store.nbytes if self._store is not None else 0
        return sum(s.nbytes for s in sums if s is not None) + pending + store

    @property
    def _mean_dt(self) -> float:
        return self._dt_sum / max(self._pairs, 1)


def column_median(values: np.ndarray) -> np.ndarray:
    """``np.median(values, axis=0)`` through one partition: np.median's overhead was a tenth of the per-frame cost."""
    n = len(values)
    k = n // 2
    if n % 2:
        return np.partition(values, k, axis=0)[k]
    part = np.partition(values, (k - 1, k), axis=0)
    return 0.5 * (part[k - 1] + part[k])


def make_estimator(method: str = "robust", *, roi: Roi | None = None,
                   params: RobustParams | ThesisParams | None = None) -> RespirationEstimator | ThesisEstimator:
    """The streaming estimator for ``method`` ("robust" or "thesis")."""
    if method == "robust":
        return RespirationEstimator(params if isinstance(params, RobustParams) else None, roi=roi)
    if method == "thesis":
        return ThesisEstimator(params if isinstance(params, ThesisParams) else None, roi=roi)
    raise ValueError(f"unknown respiration method {method!r}; expected one of {METHODS}")


def estimate_respiration(images: Sequence[np.ndarray], stamps: Sequence[float], *, method: str = "robust",
                         roi: Roi | None = None,
                         params: RobustParams | ThesisParams | None = None) -> RespirationResult:
    """Respiration of one window of images with their stamps (seconds)."""
    if len(images) != len(stamps):
        raise ValueError(f"got {len(images)} images but {len(stamps)} stamps")
    estimator = make_estimator(method, roi=roi, params=params)
    for stamp, image in zip(stamps, images):
        estimator.push(float(stamp), image)
    return estimator.result()


def respiratory_distress(result: RespirationResult) -> tuple[int | None, str]:
    """The DTC ``respiratory_distress`` field from a respiration result, or None with the reason.

    Rule: an apnoea pause, a rate outside the normal adult range (10–30 BPM, the bounds triage protocols
    such as START use) or arrhythmic breathing means distress (1); a confident in-range rate with a regular
    rhythm means none (0). Anything else is left out: a wrong value costs 4 points, a missing one nothing.
    """
    if result.apnoea:
        return 1, "apnoea pause detected"
    if result.rr_bpm is not None and not NORMAL_RR_BPM[0] <= result.rr_bpm <= NORMAL_RR_BPM[1]:
        return 1, f"rate {result.rr_bpm:.1f} BPM outside {NORMAL_RR_BPM[0]:.0f}-{NORMAL_RR_BPM[1]:.0f} BPM"
    if result.arrhythmic:
        return 1, "arrhythmic breathing"
    if result.rr_bpm is not None and result.arrhythmic is False:
        return 0, "regular breathing at a normal rate"
    return None, result.arrhythmia_reason or result.reason or "rhythm could not be judged"


class RespirationSkill:
    """Chest-window skill: ``rr`` and ``respiratory_distress`` from the window's timestamped frames."""

    window = "chest"

    def __init__(self, *, method: str = "robust", roi: Roi | None = None,
                 params: RobustParams | ThesisParams | None = None) -> None:
        make_estimator(method, roi=roi, params=params)  # validates the method early
        self.method = method
        self.roi = roi
        self.params = params

    def estimator(self) -> RespirationEstimator | ThesisEstimator:
        """A fresh streaming estimator: push frames as the window runs, ask ``result()`` to end it early."""
        return make_estimator(self.method, roi=self.roi, params=self.params)

    def analyse(self, frames: Sequence[CameraFrame]) -> SkillOutcome:
        """Run the estimator over ``frames`` (their ``stamp``s give the sample times)."""
        estimator = self.estimator()
        try:
            for frame in frames:
                estimator.push(float(frame.stamp), frame.image)
        except ValueError as exc:
            reason = f"unusable chest frames: {exc}"
            return SkillOutcome(reasons={"rr": reason, "respiratory_distress": reason},
                                diagnostics={"method": self.method})
        return self.outcome(estimator.result())

    @staticmethod
    def outcome(result: RespirationResult) -> SkillOutcome:
        """Report fields from a result: ``rr`` when confident, ``respiratory_distress`` by the rule."""
        fields: dict[str, float | int] = {}
        reasons: dict[str, str] = {}
        if result.rr_bpm is not None:
            fields["rr"] = round(result.rr_bpm, 1)
        else:
            reasons["rr"] = result.reason or "no rate"
        distress, why = respiratory_distress(result)
        if distress is None:
            reasons["respiratory_distress"] = why
        else:
            fields["respiratory_distress"] = distress
        return SkillOutcome(fields=fields, confidence=result.confidence, reasons=reasons,
                            diagnostics={**result.to_json(), "distress_reason": why})
