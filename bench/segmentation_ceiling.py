"""Segmentation ceiling of the classical detector on generated scenes: was each person ever cut out cleanly?

The generator knows which returns are whose (``OodScene.owner``: person k owns the returns labelled k, all of
them, even those below the ground clearance the detector drops). A person has a *clean piece* when some object
or part the detector forms (``ClassicalPeopleDetector.segment``) holds at least half of the person's returns
and at most half of that piece's returns are someone else's (``CLEAN_SHARE``). The share of scored
people with a clean piece bounds the recall any classifier could reach on those pieces. Each miss is put in
one cause, in the order the detector's steps run:

- ``no clean piece``: segmentation (the person is merged with an obstacle, or split into small bits);
- ``clean, not judged``: a clean piece exists but the detector never measured it (it failed the bulk size
  gate run on every object and part, or it is a part below the size the detector splits an object at);
- ``clean, size gate``: the clean piece was measured and fits no body envelope (height, extent, not on the
  ground, range);
- ``clean, scored low``: the classifier scored the clean piece below its threshold;
- ``clean, kept but unmatched``: judged a person but not kept by ``select`` or too far from the truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hardware.sim.ood_lidar.scenes import OodScene
from skills.navigation.people_detection import ClassicalPeopleDetector

CLEAN_SHARE = 0.5
CAUSES = ("no clean piece", "clean, not judged", "clean, size gate", "clean, scored low", "clean, kept but unmatched")


def _is_clean(pixels: np.ndarray, person_flat: np.ndarray, n_person: int) -> bool:
    """Whether the piece at flat ``pixels`` is a clean piece of the person (``CLEAN_SHARE`` both ways)."""
    mine = int(person_flat[pixels].sum())
    return mine >= CLEAN_SHARE * n_person and pixels.size - mine <= CLEAN_SHARE * pixels.size


def best_piece(labels: np.ndarray, person: np.ndarray) -> tuple[float, float]:
    """(held, foreign) of the piece of ``labels`` holding most of the person among those at most half foreign,
    (0, 0) when there is none: how cleanly the person was cut out."""
    on = labels.reshape(-1)
    n_person = int(person.sum())
    if n_person == 0 or on.max(initial=-1) < 0:
        return 0.0, 0.0
    size = np.bincount(on[on >= 0])
    mine = np.bincount(on[person.reshape(-1) & (on >= 0)], minlength=size.size)
    foreign = (size - mine) / np.maximum(size, 1)
    ok = np.flatnonzero((foreign <= CLEAN_SHARE) & (mine > 0))
    if ok.size == 0:
        return 0.0, 0.0
    b = ok[np.argmax(mine[ok])]
    return float(mine[b] / n_person), float(foreign[b])


def person_causes(detector: ClassicalPeopleDetector, scene: OodScene, scored: dict) -> list[tuple[object, bool, str, str]]:
    """For each scored person of ``scene`` (``scored`` is ``score_ood_scene``'s result): (truth, clean, cause,
    detail), ``clean`` whether the person has a clean piece, the cause ``"found"`` for a hit, else one of
    ``CAUSES``; ``detail`` the best object's and part's (held, foreign) shares and the clean judged piece."""
    seg = detector.segment(scene.frame)
    found = detector.candidates(scene.frame)
    judged = [] if isinstance(found, str) else found[0]
    index = {id(p): k for k, p in enumerate(scene.people)}
    out = []
    for p, hit in [(q, True) for q in scored["hits"]] + [(q, False) for q in scored["missed"]]:
        person = scene.owner == index[id(p)]
        n_person = int(person.sum())
        if isinstance(seg, str):
            out.append((p, False, "found" if hit else CAUSES[0], seg))
            continue
        (oh, of), (ph, pf) = best_piece(seg.objects, person), best_piece(seg.parts, person)
        clean = max(oh, ph) >= CLEAN_SHARE
        detail = f"{n_person} returns; best object held {oh:.2f} foreign {of:.2f}, best part held {ph:.2f} foreign {pf:.2f}"
        flat = person.reshape(-1)
        mine = [c for c in judged if _is_clean(c.pixels, flat, n_person)]
        for c in mine:
            detail += f"; judged {'whole' if c.whole else 'part'} {c.pixels.size} px {c.verdict} log-odds {c.log_odds:.2f}"
        if hit or not clean:
            out.append((p, clean, "found" if hit else CAUSES[0], detail))
            continue
        if not mine:
            cause = CAUSES[1]
        elif any(c.verdict == "person" for c in mine):
            cause = CAUSES[4]
        elif any(c.verdict.startswith("not_a_body") for c in mine):
            cause = CAUSES[3]
        else:
            cause = CAUSES[2]
        out.append((p, clean, cause, detail))
    return out


@dataclass
class CeilingTally:
    """Counts of scored people by group (all, near an obstacle or not, obstacle family, posture) and cause."""

    rows: dict[str, dict[str, int]] = field(default_factory=dict)

    def add(self, results: list[tuple[object, bool, str, str]]) -> None:
        """Tally one scene's ``person_causes``."""
        for p, clean, cause, _ in results:
            groups = ["all", "near obstacle" if p.neighbour is not None else "not near", f"posture {p.posture}"]
            if p.neighbour is not None:
                groups += [f"near {p.neighbour.split(':')[0]}", f"near, {p.posture}"]
            for g in groups:
                row = self.rows.setdefault(g, {})
                row[cause] = row.get(cause, 0) + 1
                row["clean"] = row.get("clean", 0) + int(clean)

    def table(self) -> list[str]:
        """One line per group: people, with a clean piece, the ceiling (their share), and people per cause."""
        cols = ("found",) + CAUSES
        head = f"{'group':<20}{'people':>7}{'clean':>7}{'ceiling':>8}" + "".join(f"{c:>{len(c) + 2}}" for c in cols)
        order = {"all": 0, "near obstacle": 1, "not near": 2}
        lines = [head]
        for g in sorted(self.rows, key=lambda g: (order.get(g, 3 if g.startswith("posture") else 4 if g.startswith("near,") else 5), g)):
            row = self.rows[g]
            total = sum(row.get(c, 0) for c in cols)
            lines.append(f"{g:<20}{total:>7}{row['clean']:>7}{row['clean'] / max(total, 1):>8.3f}"
                         + "".join(f"{row.get(c, 0):>{len(c) + 2}}" for c in cols))
        return lines
