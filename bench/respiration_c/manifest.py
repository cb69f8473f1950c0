"""Frozen sets C ("before") and D ("after"): a committed manifest per set, and the refusal to evaluate a set
the generator no longer reproduces.

Per clip the manifest keeps the spec (drawn from family and seed), the truth and a SHA-256 of the rendered
stamps and frames. Loading re-draws every spec and refuses on any difference; rendering for evaluation
re-hashes the frames and refuses at the clip's end if the digest differs.

    python bench/respiration_c/manifest.py freeze C D --jobs 2   # (re)write set_c.json, set_d.json: only when told to
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Iterator

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))

from respiration_c.render import FrameDigest, frames_of, stamps_of  # noqa: E402
from respiration_c.spec import sample_spec  # noqa: E402
from respiration_c.truth import truth_of  # noqa: E402

# Per family, clips per set: as many as sets A and B hold (more would take the two sets' run past ~10 min).
COMPOSITION = {"still": 8, "rocking": 8, "shift": 6, "irregular": 6, "apnoea": 3, "nosignal": 3}
SET_SEEDS = {"C": 30_000, "D": 40_000}
HEAD_FRAMES = 8  # the manifest also hashes a clip's first frames alone, for a quick check that it still renders


class DriftError(Exception):
    """The generator no longer draws or renders what the manifest froze."""


def manifest_path(name: str) -> Path:
    """Where set ``name``'s manifest lives."""
    return HERE / f"set_{name.lower()}.json"


def set_entries(name: str) -> list[tuple[str, int]]:
    """(family, seed) of every clip of set ``name``."""
    if name not in SET_SEEDS:
        raise DriftError(f"no set {name!r} here; this generator's sets are {', '.join(SET_SEEDS)}")
    base = SET_SEEDS[name]
    return [(family, base + 100 * k + i) for k, (family, n) in enumerate(COMPOSITION.items()) for i in range(n)]


def truth_json(spec: dict[str, Any]) -> dict[str, Any]:
    """The clip's truth as stored in a manifest (the format of sets A and B)."""
    truth = truth_of(spec, stamps_of(spec))
    return {"rate_bpm": None if truth.rate_bpm is None else round(truth.rate_bpm, 4),
            "arrhythmic": truth.arrhythmic,
            "apnoea_spans_s": [[round(a, 3), round(b, 3)] for a, b in truth.apnoea_spans_s]}


def freeze_clip(family: str, seed: int) -> dict[str, Any]:
    """Render one clip and return its manifest entry."""
    spec = sample_spec(family, seed)
    digest, head = FrameDigest(), FrameDigest()
    count = 0
    for stamp, frame in frames_of(spec):
        digest.add(stamp, frame)
        if count < HEAD_FRAMES:
            head.add(stamp, frame)
        count += 1
    return {"family": family, "seed": seed, "spec": spec, "truth": truth_json(spec), "frames": count,
            "sha256": digest.hexdigest(), "sha256_head": head.hexdigest()}


def freeze(name: str, jobs: int = 1) -> Path:
    """Render every clip of set ``name`` and write its manifest."""
    entries = set_entries(name)
    families, seeds = [f for f, _ in entries], [s for _, s in entries]
    if jobs <= 1:
        clips = [freeze_clip(f, s) for f, s in entries]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            clips = list(pool.map(freeze_clip, families, seeds))
    for c in clips:
        s = c["spec"]
        print(f"set {name}: {c['family']:9s} seed {c['seed']} {s['width']}x{s['height']} {s['fps']:.0f} fps "
              f"{s['duration_s']:.1f} s truth {c['truth']['rate_bpm']}", flush=True)
    path = manifest_path(name)
    path.write_text(json.dumps({"set": name, "generator": "bench/respiration_c", "clips": clips}, indent=1) + "\n")
    return path


def load(name: str) -> list[dict[str, Any]]:
    """The frozen clips of set ``name``, after checking every spec against the generator's draw."""
    path = manifest_path(name)
    if not path.is_file():
        raise DriftError(f"{path}: no manifest for set {name}; freeze it first (manifest.py freeze {name})")
    clips = json.loads(path.read_text())["clips"]
    for clip in clips:
        drawn = json.loads(json.dumps(sample_spec(clip["family"], clip["seed"])))
        if drawn != clip["spec"]:
            changed = sorted(k for k in set(drawn) | set(clip["spec"]) if drawn.get(k) != clip["spec"].get(k))
            raise DriftError(f"{path}: clip {clip['family']} seed {clip['seed']}: the generator now draws other "
                             f"{', '.join(changed)}; the set has drifted and is not evaluated")
    return clips


def verified_frames(clip: dict[str, Any]) -> Iterator[tuple[float, Any]]:
    """Render a frozen clip frame by frame; raise DriftError at the end if its frames differ from the digest."""
    digest = FrameDigest()
    count = 0
    for stamp, frame in frames_of(clip["spec"]):
        digest.add(stamp, frame)
        count += 1
        yield stamp, frame
    if count != clip["frames"] or digest.hexdigest() != clip["sha256"]:
        raise DriftError(f"clip {clip['family']} seed {clip['seed']}: rendered frames differ from the frozen "
                         f"set ({count} frames, digest {digest.hexdigest()[:12]} vs {clip['sha256'][:12]}); "
                         f"the generator has changed: re-freeze with new seeds")


def check_head(clip: dict[str, Any]) -> None:
    """Render only a frozen clip's first HEAD_FRAMES frames; raise DriftError if they differ from the manifest."""
    head = FrameDigest()
    for k, (stamp, frame) in enumerate(frames_of(clip["spec"])):
        if k == HEAD_FRAMES:
            break
        head.add(stamp, frame)
    if head.hexdigest() != clip["sha256_head"]:
        raise DriftError(f"clip {clip['family']} seed {clip['seed']}: its first {HEAD_FRAMES} frames differ from "
                         f"the frozen set; the generator has changed: re-freeze with new seeds")


def main() -> None:
    """``freeze [C] [D]``: write the manifests (both by default)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["freeze"])
    parser.add_argument("sets", nargs="*", default=["C", "D"])
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    for name in args.sets:
        print(f"wrote {freeze(name, args.jobs)}")


if __name__ == "__main__":
    main()
