"""What backs a reported breathing rate: independent estimates of the same rate that agree.

Why: the confidence terms say how separable the breathing looks, in quantities whose scale depends on how a
renderer draws (energy shares, extents). Whether two estimates of the same rate agree does not: a rate the
scene really breathes at is the rate of every part of the chest and of every way of measuring it, while a
rocking's harmonic or intermodulation, a flow artefact or noise is voted for by some cells and not by others,
and is a spectral peak the waveform's breaths do not count. So the voters are split in two along the axis
their positions spread most (halves either side of the median, disjoint in space: two looks at the chest
that share no cell), each half votes its own rate, and the reported rate is withheld when an estimate of it
disagrees by more than the scorer's tolerance (a rate further than that from an estimate of the same
quantity cannot be trusted to be within it). The estimates of a regular breath are the two halves' spectral
votes and the breath count on all the voters; of an irregular one (reported as its count), the two halves'
counts, since the spectral peak is then only the dominant phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skills.physiology.breathing_spectrum import parabolic_peak


@dataclass(frozen=True)
class RateEvidence:
    """Independent estimates of one window's rate, by name (BPM; a missing estimate is left out)."""

    estimates: dict[str, float]

    def disagreeing(self, rate_bpm: float, names: tuple[str, ...], tolerance_bpm: float) -> tuple[str, float] | None:
        """The estimate among ``names`` furthest from ``rate_bpm`` when it is beyond ``tolerance_bpm``, else None."""
        gaps = [(abs(self.estimates[n] - rate_bpm), n) for n in names if n in self.estimates]
        if not gaps:
            return None
        gap, name = max(gaps)
        return (name, self.estimates[name]) if gap > tolerance_bpm else None

    def rounded(self) -> dict[str, float]:
        """JSON-ready diagnostics."""
        return {k: round(v, 2) for k, v in self.estimates.items()}


def split_by_position(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the two halves of points ``xy`` (n, 2) either side of the median along their principal axis.

    The axis the voters spread most along gives two halves that are as far apart as the voters allow, so
    they share as little flow (Farneback's window couples neighbouring cells) as possible.
    """
    centred = xy - xy.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0] if len(xy) > 1 else np.array([1.0, 0.0])
    order = np.argsort(centred @ axis, kind="stable")
    half = len(order) // 2
    return np.sort(order[:half]), np.sort(order[len(order) - half:])


def voted_rate(shares: np.ndarray, freqs_bpm: np.ndarray) -> float:
    """The rate the cells with normalised spectra ``shares`` (cells, rates) vote for: the peak of their mean,
    placed between the trial rates (as the whole window's vote)."""
    spectrum = shares.mean(axis=0)
    j = int(np.argmax(spectrum))
    return float(freqs_bpm[0] + parabolic_peak(spectrum, j)[0] * (freqs_bpm[1] - freqs_bpm[0]))
