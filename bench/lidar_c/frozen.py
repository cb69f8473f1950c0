"""Frozen sets C and D: manifests of scene specs and range-image checksums, and the check that refuses drift.

A frozen scene is re-rendered from its spec and its range image (quantised to 0.1 mm, so the last bit of
a float cannot flip it) must hash to the manifest's checksum; any change to the generator that alters a
frozen scene raises ``FrozenSetDrift`` naming the scene, instead of quietly measuring a different set.
Each set has its own manifest file, so freezing D never rewrites C's. A set records the generator version
that renders it (``generator_version``); C's manifest predates versions and is read as version 1.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from bench.lidar_c.scenes import Scene, SceneSpec, build_scene

MANIFEST = Path(__file__).resolve().parents[1] / "data" / "detection_set_c.json"
MANIFEST_D = MANIFEST.with_name("detection_set_d.json")
MANIFESTS = {"C": MANIFEST, "D": MANIFEST_D}


class FrozenSetDrift(RuntimeError):
    """A frozen scene no longer renders to its recorded checksum (the generator changed)."""


def checksum(range_m: np.ndarray) -> str:
    """sha256 of the range image quantised to 0.1 mm, with its shape."""
    q = np.round(np.asarray(range_m, dtype=np.float64) * 10_000).astype("<i8")
    h = hashlib.sha256(f"{q.shape}".encode())
    h.update(q.tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class FrozenScene:
    spec: SceneSpec
    checksum: str
    set_name: str = "C"

    def scene(self) -> Scene:
        """Re-render the scene and refuse it if it drifted from the manifest."""
        scene = build_scene(self.spec)
        got = checksum(scene.frame.range_m)
        if got != self.checksum:
            raise FrozenSetDrift(f"set {self.set_name} scene seed {self.spec.seed} ({'night' if self.spec.night else 'day'}) renders to "
                                 f"{got[:12]}..., the manifest froze {self.checksum[:12]}...: the generator changed; "
                                 "a frozen set is never re-frozen to fit a detector (on an AVX-512 machine, pin the code paths the sets "
                                 "were frozen with before numpy loads: OPENBLAS_CORETYPE=Haswell and NPY_DISABLE_CPU_FEATURES="
                                 "'X86_V4 AVX512_SKX AVX512_ICL', as the bench scripts do)")
        return scene


@dataclass(frozen=True)
class FrozenSet:
    name: str
    note: str
    entries: tuple[FrozenScene, ...]

    def scenes(self) -> Iterator[Scene]:
        for e in self.entries:
            yield e.scene()


def freeze(name: str, note: str, specs: list[SceneSpec]) -> dict:
    """The manifest record of a set: every scene's spec, what was drawn from it, and its checksum."""
    versions = {s.version for s in specs}
    if len(versions) != 1:
        raise ValueError(f"set {name}: one generator version per set, got {sorted(versions)}")
    rows = []
    for spec in specs:
        scene = build_scene(spec)
        rows.append({**scene.summary(), "checksum": checksum(scene.frame.range_m)})
    version = versions.pop()
    return {"name": name, "note": note, **({"generator_version": version} if version != 1 else {}), "scenes": rows}


def write_manifest(path: Path, sets: list[dict]) -> None:
    if path.exists():
        raise FileExistsError(f"{path} exists: a frozen set is never re-frozen")
    path.write_text(json.dumps({"generator": "bench.lidar_c", "sets": sets}, indent=1) + "\n")


def read_manifest(path: Path = MANIFEST) -> dict[str, FrozenSet]:
    """The frozen sets of a manifest, by name; a clear error if it is missing or malformed."""
    if not path.exists():
        raise FileNotFoundError(f"no manifest at {path}: freeze it with `python bench/detection_eval_c.py --freeze`")
    try:
        data = json.loads(path.read_text())
        out = {}
        for s in data["sets"]:
            version = int(s.get("generator_version", 1))
            out[s["name"]] = FrozenSet(s["name"], s["note"], tuple(
                FrozenScene(SceneSpec(int(r["seed"]), bool(r["night"]), version), str(r["checksum"]), s["name"]) for r in s["scenes"]))
        return out
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"manifest {path} is malformed: {exc!r}") from None
