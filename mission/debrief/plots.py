"""The debrief's pictures, drawn with matplotlib's Agg canvas into PNG bytes (no display, no pyplot state).

Each function takes the model's plain data and returns base64 PNG text for an ``<img>``; the site map also
returns where (in image pixels) it drew each reported casualty, so the page can carry the drawing as data.
"""

from __future__ import annotations

import base64
import io
from typing import Any, Sequence

import cv2
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Affine2D

from mission.debrief.model import INSPECTION_PHASES, PHASES, Debrief
from skills.physiology.body_proportions import LIMBS
from skills.physiology.keypoints import COCO_KEYPOINTS

PHASE_COLOURS = dict(zip(PHASES, ("#1f77b4", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#ff7f0e", "#bcbd22",
                                  "#2ca02c", "#7f7f7f", "#000000", "#d62728")))
VERDICT_COLOURS = {"normal": "#2ca02c", "amputation": "#d62728", "not_testable": "#999999"}
REPORTED, TRUTH = "#d62728", "#1f77b4"
SCORE_RADIUS_M = 2.0  # the DTC location rule: a report within 2 m of the casualty scores
DPI = 100


def _title(ax: Any, text: str, fontsize: float = 9) -> None:
    """A title above the axes, placed by hand: ``set_title`` lays every axis' ticks out again to place its own."""
    ax.text(0.5, 1.02, text, transform=ax.transAxes, ha="center", va="bottom", fontsize=fontsize)


def _few_ticks(*axes: Any, n: int = 5) -> None:
    """At most ``n`` ticks an axis: ticks are most of what a small plot costs to draw."""
    for ax in axes:
        ax.xaxis.set_major_locator(MaxNLocator(n))
        ax.yaxis.set_major_locator(MaxNLocator(n))


def _png(fig: Figure) -> str:
    canvas = FigureCanvasAgg(fig)
    buf = io.BytesIO()
    canvas.print_png(buf)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def site_map(model: Debrief, width_in: float = 10.0) -> tuple[str, dict[str, Any]]:
    """The site: fence, the robot's map, obstacles, the path by phase, detections, casualties, viewpoints.

    Returns the PNG and the drawing as data: each reported casualty's site metres and the pixel (from the
    image's top-left) its marker's centre was drawn at, read from the axes' own transform after drawing.
    """
    x0, x1, y0, y1 = _extent(model)
    axes_w = 0.62 * width_in  # the legend takes the right third
    height_in = min(max(axes_w * (y1 - y0) / max(x1 - x0, 1e-6) + 0.9, 4.5), 14.0)
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    ax = fig.add_axes((0.06, 0.6 / height_in, 0.62, 1 - 0.8 / height_in))
    _draw_map_image(ax, model)
    if model.site:
        ax.add_patch(Polygon(model.site["fence"], closed=True, fill=False, ec="black", lw=1.5, ls="--",
                             label="geofence"))
    for k, corners in enumerate((model.truth or {}).get("obstacles", [])):
        ax.add_patch(Polygon(corners, closed=True, fc="#c8b08a", ec="#6b5530", alpha=0.8,
                             label="obstacle (truth)" if k == 0 else None))
    _draw_path(ax, model)
    for k, e in enumerate(model.events_of("track_confirmed")):
        x, y = model.to_site(*e["odom"])
        ax.plot(x, y, "x", color="#555555", ms=7, mew=1.5, label="detection (confirmed track)" if k == 0 else None)
    _draw_viewpoints(ax, model)
    for k, c in enumerate(model.casualties):
        if c.truth is not None:
            tx, ty = c.truth["x"], c.truth["y"]
            ax.add_patch(Circle((tx, ty), SCORE_RADIUS_M, fill=False, ec=TRUTH, lw=1, ls=":"))
            ax.plot(tx, ty, "*", color=TRUTH, ms=11, label="casualty (truth) with 2 m circle" if k == 0 else None)
            if c.site_xy is not None:
                ax.plot([tx, c.site_xy[0]], [ty, c.site_xy[1]], "-", color="#444444", lw=0.8)
    drawn = [c for c in model.casualties if c.site_xy is not None]
    if drawn:
        xs, ys = zip(*(c.site_xy for c in drawn))
        ax.plot(xs, ys, "o", color=REPORTED, ms=7, mec="white", mew=0.8, label="reported location", zorder=5)
        for c in drawn:
            ax.annotate(str(c.casualty_id), c.site_xy, xytext=(5, 5), textcoords="offset points", fontsize=8,
                        color=REPORTED, zorder=6)
    for t in (model.truth or {}).get("casualties", []):  # casualties never matched by a report
        if not any(c.truth is t for c in model.casualties):
            ax.plot(t["x"], t["y"], "*", color="#aaaaaa", ms=11)
            ax.add_patch(Circle((t["x"], t["y"]), SCORE_RADIUS_M, fill=False, ec="#aaaaaa", lw=1, ls=":"))
    ax.set_aspect("equal")
    ax.set_xlabel("site x (m, east)")
    ax.set_ylabel("site y (m, north)")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    height = fig.get_size_inches()[1] * DPI
    data = {"width": int(round(fig.get_size_inches()[0] * DPI)), "height": int(round(height)), "casualties": []}
    for c in drawn:
        u, v = ax.transData.transform(c.site_xy)
        data["casualties"].append({"casualty_id": c.casualty_id, "x": round(c.site_xy[0], 4),
                                   "y": round(c.site_xy[1], 4), "px": [round(float(u), 2), round(height - float(v), 2)],
                                   "latitude": c.body["location"]["latitude"],
                                   "longitude": c.body["location"]["longitude"]})
    data["truth"] = [{"name": t["name"], "x": t["x"], "y": t["y"]} for t in (model.truth or {}).get("casualties", [])]
    return _png(fig), data


def _extent(model: Debrief) -> tuple[float, float, float, float]:
    """x0, x1, y0, y1 (site metres) showing the fence, the path and every report, with a small margin."""
    pts = [(s.x, s.y) for s in model.samples] + [c.site_xy for c in model.casualties if c.site_xy]
    if model.site:
        pts += [tuple(p) for p in model.site["fence"]]
    xs, ys = zip(*pts)
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = 0.03 * max(x1 - x0, y1 - y0, 1.0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _draw_map_image(ax: Any, model: Debrief) -> None:
    m = model.map
    if not m:
        return
    img = cv2.imdecode(np.frombuffer(base64.b64decode(m["png"]), np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        return
    rgba = np.zeros(img.shape + (4,), dtype=float)
    rgba[img == 128] = (0.93, 0.96, 1.0, 1.0)  # free
    rgba[img == 255] = (0.25, 0.25, 0.25, 1.0)  # occupied
    h, w = img.shape
    res = m["resolution"]
    pose = model.odom_to_site
    transform = Affine2D().rotate(pose.yaw).translate(pose.x, pose.y) + ax.transData
    ax.imshow(rgba, origin="lower", extent=(m["x_min"], m["x_min"] + w * res, m["y_min"], m["y_min"] + h * res),
              transform=transform, interpolation="nearest", zorder=0)
    ax.add_patch(Rectangle((0, 0), 0, 0, fc=(0.25, 0.25, 0.25), label=f"map ({m['source']}): occupied"))
    ax.add_patch(Rectangle((0, 0), 0, 0, fc=(0.93, 0.96, 1.0), ec="#cccccc", label=f"map ({m['source']}): free"))


def _draw_path(ax: Any, model: Debrief) -> None:
    s = model.samples
    for phase in PHASES + ("",):
        segs = [[(a.x, a.y), (b.x, b.y)] for a, b in zip(s, s[1:]) if a.phase == phase]
        if segs:
            ax.add_collection(LineCollection(segs, colors=PHASE_COLOURS.get(phase, "#bbbbbb"), linewidths=2,
                                             label=f"path: {phase or 'other'}", zorder=3))


def _draw_viewpoints(ax: Any, model: Debrief) -> None:
    first_v = first_l = True
    for e in model.events_of("viewpoints"):
        for i, (x, y) in enumerate(e.get("vertices", [])):
            sx, sy = model.to_site(x, y)
            if i in e.get("lost", []):
                ax.plot(sx, sy, "s", mfc="none", mec="#d62728", ms=6, label="viewpoint lost" if first_l else None)
                first_l = False
            else:
                ax.plot(sx, sy, "s", color="#ff7f0e", ms=4, label="viewpoint visited" if first_v else None)
                first_v = False


def timeline(model: Debrief) -> str:
    """One row per casualty (its track's inspection phases over time) and one for exploring; faults as red
    crosses on the row (and time) they happened, pauses as grey bands across every row."""
    rows = [(f"casualty {c.casualty_id}", c.track) for c in model.casualties if c.track is not None]
    fig = Figure(figsize=(10.0, 0.5 * len(rows) + 1.6), dpi=DPI)
    ax = fig.add_axes((0.14, 0.8 / (0.5 * len(rows) + 1.6), 0.70, 1 - 1.1 / (0.5 * len(rows) + 1.6)))
    labels = [name for name, _ in rows] + ["exploring / other"]
    s = model.samples
    for k, (_, track) in enumerate(rows):
        for phase in INSPECTION_PHASES:
            spans = [(a.t, b.t - a.t) for a, b in zip(s, s[1:]) if a.track == track and a.phase == phase]
            if spans:
                ax.broken_barh(spans, (k - 0.35, 0.7), color=PHASE_COLOURS[phase], label=phase if k == 0 else None)
    other = [(a.t, b.t - a.t, a.phase) for a, b in zip(s, s[1:]) if a.track is None]
    for phase in ("Explore", "Setup", "Flush reports", ""):
        spans = [(t, d) for t, d, p in other if p == phase]
        if spans:
            ax.broken_barh(spans, (len(rows) - 0.35, 0.7), color=PHASE_COLOURS.get(phase, "#dddddd"),
                           label=phase or "other")
    for a, b in zip(s, s[1:]):
        if a.paused:
            ax.axvspan(a.t, b.t, color="#000000", alpha=0.12, lw=0)
    by_track = {track: k for k, (_, track) in enumerate(rows)}
    for f in model.events_of("failure") + model.events_of("internal_error"):
        t = f.get("t", 0.0)
        during = next((a.track for a, b in zip(s, s[1:]) if a.t <= t < b.t), None)
        row = by_track.get(during, len(rows))
        ax.plot(t, row, "x", color="#d62728", ms=8, mew=2)
        ax.annotate(str(f.get("behaviour", "internal error")), (t, row - 0.38), fontsize=6, color="#d62728")
    for e in model.events_of("paused"):
        ax.annotate(f"paused: {str(e.get('reason', ''))[:40]}", (e["t"], len(rows) + 0.3), fontsize=6,
                    color="#444444")
    ax.set_yticks(range(len(labels)), labels)
    ax.set_ylim(-0.6, len(labels) - 0.4)
    ax.invert_yaxis()
    ax.set_xlim(0, max(model.duration_s, 1.0))
    ax.set_xlabel("mission time (s); red x: a behaviour's failure; grey band: mission paused")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    return _png(fig)


def pulse(series: dict[str, Sequence[float]], hr_bpm: float | None) -> str:
    """The face window's pulse trace and its spectrum, with the reported rate marked."""
    fig = Figure(figsize=(7.0, 2.4), dpi=DPI)
    a, b = fig.add_axes((0.08, 0.22, 0.50, 0.68)), fig.add_axes((0.66, 0.22, 0.32, 0.68))
    a.plot(series["pulse_t_s"], series["pulse"], color="#d62728", lw=1)
    a.set_xlabel("s from the window's start")
    _title(a, "pulse (skin colour, band-passed)", fontsize=9)
    _spectrum(a, b, series, hr_bpm, "#d62728", "BPM")
    return _png(fig)


def breathing(series: dict[str, Sequence[float]], removed: Sequence[Sequence[float]], rr_bpm: float | None) -> str:
    """The chest's motion with the spans the skill removed for body motion shaded, and its spectrum."""
    fig = Figure(figsize=(7.0, 2.4), dpi=DPI)
    a, b = fig.add_axes((0.08, 0.22, 0.50, 0.68)), fig.add_axes((0.66, 0.22, 0.32, 0.68))
    a.plot(series["motion_t_s"], series["motion_px"], color="#1f77b4", lw=1)
    for k, (t0, t1) in enumerate(removed):
        a.axvspan(t0, t1, color="#ff7f0e", alpha=0.35, lw=0, label="removed: body motion" if k == 0 else None)
    if removed:
        a.legend(fontsize=7, loc="upper right")
    a.set_xlabel("s from the window's start")
    _title(a, "chest motion (px, main axis)", fontsize=9)
    _spectrum(a, b, series, rr_bpm, "#1f77b4", "breaths per minute")
    return _png(fig)


def _spectrum(a, b, series: dict[str, Sequence[float]], reported: float | None, colour: str, unit: str) -> None:
    """The right-hand panel the pulse and breathing plots share: the spectrum, the reported rate marked."""
    b.plot(series["spectrum_bpm"], series["spectrum_power"], color="#333333", lw=1)
    if reported is not None:
        b.axvline(reported, color=colour, ls="--", lw=1)
    b.set_xlabel(unit)
    _few_ticks(a, b)
    _title(b, "spectrum" + (f" (reported {reported:g})" if reported is not None else ""), fontsize=9)
    b.set_yticks([])


def skeleton(points: Sequence[Sequence[float] | None], limbs: dict[str, str],
             views: Sequence[Sequence[float]]) -> str:
    """The triangulated skeleton from above (with the camera positions it rests on) and from the side,
    each limb in its verdict's colour; joints never triangulated are left out."""
    pts = {name: np.asarray(p, dtype=float) for name, p in zip(COCO_KEYPOINTS, points) if p is not None}
    fig = Figure(figsize=(9.0, 3.0), dpi=DPI)
    ring = fig.add_axes((0.04, 0.14, 0.25, 0.74))
    top, side = fig.add_axes((0.36, 0.14, 0.27, 0.74)), fig.add_axes((0.70, 0.14, 0.28, 0.74))
    found = np.array(list(pts.values())) if pts else np.zeros((0, 3))
    centre = found[:, :2].mean(axis=0) if len(found) else np.zeros(2)
    # The side view looks across the body's long axis (the main direction of the joints on the ground).
    axis = np.array([1.0, 0.0])
    if len(found) >= 2:
        _, _, vt = np.linalg.svd(found[:, :2] - centre, full_matrices=False)
        axis = vt[0]
    along = lambda p: float((p[:2] - centre) @ axis)  # noqa: E731 - a projection, named for reading
    torso = [("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
             ("right_shoulder", "right_hip"), ("nose", "left_shoulder"), ("nose", "right_shoulder")]
    for a_name, b_name in torso:
        if a_name in pts and b_name in pts:
            p, q = pts[a_name], pts[b_name]
            top.plot([p[0], q[0]], [p[1], q[1]], color="#444444", lw=1.5)
            side.plot([along(p), along(q)], [p[2], q[2]], color="#444444", lw=1.5)
    for limb, joints in LIMBS.items():
        colour = VERDICT_COLOURS.get(limbs.get(limb, ""), "#999999")
        chain = [pts[j] for j in joints if j in pts]
        if len(chain) >= 2:
            c = np.array(chain)
            top.plot(c[:, 0], c[:, 1], "-o", color=colour, lw=2.5, ms=3, label=f"{limb}: {limbs.get(limb, '?')}")
            side.plot([along(p) for p in chain], c[:, 2], "-o", color=colour, lw=2.5, ms=3)
    if len(views):
        v = np.asarray(views, dtype=float)
        ring.plot(v[:, 0], v[:, 1], ".", color="#ff7f0e", ms=3, label=f"camera, {len(v)} frames")
    for limb, joints in LIMBS.items():
        chain = np.array([pts[j] for j in joints if j in pts])
        if len(chain) >= 2:
            ring.plot(chain[:, 0], chain[:, 1], "-", color=VERDICT_COLOURS.get(limbs.get(limb, ""), "#999999"), lw=1.5)
    ring.set_aspect("equal", adjustable="datalim")
    _title(ring, "the views (from above)", fontsize=9)
    ring.legend(fontsize=6, loc="lower left")
    ring.set_xticks([])
    ring.set_yticks([])
    top.set_aspect("equal", adjustable="datalim")
    _title(top, "skeleton from above (odometry m)", fontsize=9)
    side.set_aspect("equal", adjustable="datalim")
    _title(side, "from the side (along the body; height m)", fontsize=9)
    top.legend(fontsize=6, loc="best")
    top.tick_params(labelsize=7)
    side.tick_params(labelsize=7)
    _few_ticks(top, side, n=4)
    return _png(fig)
