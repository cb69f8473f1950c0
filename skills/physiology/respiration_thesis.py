"""Algorithm 1 of the thesis (section 2.3), as written, kept so the robust method can always be compared.

Resize and grey, Farneback flow between consecutive frames, the per-pixel angle θ = atan2(v, u), a moving
average, a per-pixel FFT with its dominant frequency and magnitude, the mask (rate band and magnitude ≥ the
p-th percentile), a histogram vote and the centre of the winning bin. The angle stack of the whole window is
kept (T x H x W), as the algorithm needs every pixel's full series for its FFT. The arrhythmia check is the
thesis' STFT-per-pixel detector over the same mask. The sample rate is assumed constant (Algorithm 1's
f_s), taken as the mean rate of the stamps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import stft

from skills.physiology.respiration_common import FarnebackParams, FrameChecks, RespirationResult, Roi, prepare_gray


@dataclass(frozen=True)
class ThesisParams:
    """Algorithm 1's inputs: band [rr_min, rr_max] BPM, magnitude percentile p, B histogram bins.

    ``smooth_frames`` is the moving-average length. Arrhythmia: STFT segments of ``stft_segment_s``, a pixel
    is irregular when its dominant-rate standard deviation exceeds ``std_threshold_bpm``, the window when
    more than ``pixel_share`` of the masked pixels are.
    """

    analysis_width: int = 160
    rr_min_bpm: float = 5.0
    rr_max_bpm: float = 60.0
    percentile: float = 90.0
    bins: int = 30
    smooth_frames: int = 5
    farneback: FarnebackParams = field(default_factory=FarnebackParams)
    stft_segment_s: float = 8.0
    std_threshold_bpm: float = 3.0
    pixel_share: float = 0.5
    min_duration_s: float = 5.0


class ThesisEstimator:
    """Algorithm 1 fed frame by frame; ``result()`` runs stages 2 and 3 over the stored angle stack."""

    method = "thesis"

    def __init__(self, params: ThesisParams | None = None, *, roi: Roi | None = None) -> None:
        self.params = params or ThesisParams()
        self.roi = roi
        self.checks = FrameChecks(min_duration_s=self.params.min_duration_s)
        self._prev: np.ndarray | None = None
        self._angles: list[np.ndarray] = []

    def push(self, stamp: float, image: np.ndarray) -> None:
        """Stage 1 for one frame: flow from the previous frame and its angle field."""
        gray = prepare_gray(image, width=self.params.analysis_width, roi=self.roi)
        if not self.checks.accept(stamp, gray, self._prev):
            return
        if self._prev is not None and self._prev.shape == gray.shape:
            flow = self.params.farneback.flow(self._prev, gray)
            self._angles.append(np.arctan2(flow[..., 1], flow[..., 0]).astype(np.float32))
        self._prev = gray

    def result(self) -> RespirationResult:
        """Stages 2 and 3: per-pixel FFT, mask, histogram vote; then the STFT arrhythmia check."""
        p = self.params
        problem = self.checks.problem()
        if problem is None and len(self._angles) < 8:
            problem = f"only {len(self._angles)} flow fields in the window"
        if problem is not None:
            return RespirationResult(None, 0.0, problem, None, problem, None, (), self.method)
        theta = np.stack(self._angles)  # (N, H, W)
        n = theta.shape[0]
        fs = (self.checks.frames - 1) / self.checks.duration_s
        theta = uniform_filter1d(theta, size=max(1, p.smooth_frames), axis=0, mode="nearest")
        flat = theta.reshape(n, -1)
        k = np.empty(flat.shape[1], np.int64)
        a_dom = np.empty(flat.shape[1], np.float32)
        for start in range(0, flat.shape[1], 4096):  # pixel chunks: the FFT need not copy the whole stack
            part = np.abs(np.fft.rfft(flat[:, start:start + 4096], axis=0))[1:n // 2 + 1]  # k = 1..N/2
            k[start:start + 4096] = np.argmax(part, axis=0)
            a_dom[start:start + 4096] = part[k[start:start + 4096], np.arange(part.shape[1])]
        f_dom = (k + 1) * fs / n
        rr = 60.0 * f_dom
        t_p = np.percentile(a_dom, p.percentile)
        mask = (rr >= p.rr_min_bpm) & (rr <= p.rr_max_bpm) & (a_dom >= t_p) & (a_dom > 0)
        if not mask.any():
            reason = "no pixel has its dominant frequency in the breathing band"
            return RespirationResult(None, 0.0, reason, None, reason, None, (), self.method)
        counts, edges = np.histogram(rr[mask], bins=p.bins, range=(p.rr_min_bpm, p.rr_max_bpm))
        i_star = int(np.argmax(counts))
        rr_hat = 0.5 * (edges[i_star] + edges[i_star + 1])
        vote_share = float(counts[i_star] / counts.sum())
        arrhythmic, evidence = self._arrhythmia(flat[:, mask], fs)
        diagnostics = {"fs_hz": round(fs, 3), "fft_bin_bpm": round(60.0 * fs / n, 3),
                       "voting_pixels": int(mask.sum()), "vote_share": round(vote_share, 3),
                       "arrhythmia": evidence}
        return RespirationResult(float(rr_hat), vote_share, None, arrhythmic,
                                 None if arrhythmic is not None else evidence.get("reason"), None, (),
                                 self.method, diagnostics)

    def _arrhythmia(self, series: np.ndarray, fs: float) -> tuple[bool | None, dict]:
        """STFT per masked pixel, dominant frequency per segment, its std, thresholded and aggregated."""
        p = self.params
        nperseg = int(round(p.stft_segment_s * fs))
        if series.shape[0] < 2 * nperseg:
            return None, {"reason": f"window shorter than two {p.stft_segment_s:.0f} s STFT segments"}
        freqs, _, z = stft(series.T, fs=fs, nperseg=nperseg, noverlap=nperseg * 3 // 4, boundary=None,
                           padded=False)
        mag = np.abs(z[:, 1:, :])  # (pixels, freqs without DC, segments)
        dom = 60.0 * freqs[1:][np.argmax(mag, axis=1)]
        spread = dom.std(axis=1)
        share = float(np.mean(spread > p.std_threshold_bpm))
        return share > p.pixel_share, {"irregular_pixel_share": round(share, 3), "segments": int(dom.shape[1])}
