"""The debrief as one HTML file: every picture inline (PNG, JPEG as data: URLs), no script, font or style
fetched at view time, so it opens from a USB stick on a laptop without a network.

The site map's drawing is also carried as data (``<script type="application/json" id="map-data">``): each
reported casualty's site metres and the pixel it was drawn at, so a reader (or a test) can check the picture
against the report without reading pixels.
"""

from __future__ import annotations

import json
from html import escape
from typing import Any, Callable

from mission.debrief.model import CasualtyView, Debrief

NOT_RECORDED = "not recorded"

STYLE = """
body{font-family:sans-serif;margin:1.5em;color:#222;max-width:1200px}
h1{font-size:1.5em} h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.6em}
h3{font-size:1.05em;margin:.8em 0 .3em}
table{border-collapse:collapse;font-size:.9em} td,th{border:1px solid #ddd;padding:2px 6px;text-align:left}
.missing{background:#fff4e5;border-left:4px solid #ff9800;padding:.4em .8em;margin:.6em 0}
.missing li{margin:.2em 0} .nr{color:#b35900;font-style:italic}
.casualty{border:1px solid #ccc;border-radius:6px;padding:.5em 1em;margin:1em 0}
.evidence{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}
.evidence figure{margin:0} figcaption{font-size:.8em;color:#555}
img.frame{height:120px;image-rendering:auto} img.tag{height:96px;image-rendering:pixelated}
.points{color:#2a7d2a;font-weight:bold}
"""


def _img(b64: str, mime: str, alt: str, cls: str = "", extra: str = "") -> str:
    return f'<img class="{cls}" alt="{escape(alt)}" src="data:{mime};base64,{b64}"{extra}>'


def _nr(what: str) -> str:
    return f'<p class="nr">{escape(what)}: {NOT_RECORDED}</p>'


def render(model: Debrief, *, site_map: tuple[str, dict[str, Any]], timeline: str,
           pulse: Callable[[dict, float | None], str], breathing: Callable[[dict, list, float | None], str],
           skeleton: Callable[[list, dict, list], str]) -> str:
    """The page's HTML from the model and the drawing functions (``mission.debrief.plots``)."""
    name = model.header.get("scenario") or model.header.get("robot") or "run"
    head = (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>Debrief: {escape(str(name))}</title><style>{STYLE}</style></head><body>")
    parts = [head, f"<h1>Debrief: {escape(str(name))}</h1>", _summary(model)]
    if model.missing:
        parts.append('<div class="missing" id="missing"><b>Missing from this run\'s files:</b><ul>' +
                     "".join(f"<li>{escape(m)}</li>" for m in model.missing) + "</ul></div>")
    if model.notes:
        parts.append("<p>Notes of the run: " + "; ".join(escape(n) for n in model.notes) + "</p>")
    png, data = site_map
    parts.append('<h2 id="map">Site map</h2>')
    parts.append(_img(png, "image/png", "site map", "map", f' id="site-map" width="{data["width"]}" '
                                                        f'height="{data["height"]}"'))
    parts.append('<script type="application/json" id="map-data">' + _json_for_script(data) + "</script>")
    parts.append('<h2 id="timeline">Timeline</h2>' + _img(timeline, "image/png", "timeline", "timeline"))
    parts.append(f'<h2 id="casualties">Casualties ({len(model.casualties)} reported)</h2>')
    if not model.casualties:
        parts.append("<p>No report was sent in this run.</p>")
    for c in model.casualties:
        parts.append(_casualty(c, pulse, breathing, skeleton))
    parts.append("</body></html>")
    return "\n".join(parts)


def _json_for_script(data: dict[str, Any]) -> str:
    """JSON safe inside a <script> element (no "</" can close it)."""
    return json.dumps(data, sort_keys=True).replace("</", "<\\/")


def _summary(model: Debrief) -> str:
    rows = [("journal", model.journal_path), ("report file", model.report_path or NOT_RECORDED),
            ("seed", model.header.get("seed", "")), ("mission time", f"{model.duration_s:.1f} s"),
            ("ended", f"{model.end['status']}" + (f" ({model.end['stopped']})" if model.end.get("stopped") else "")
             if model.end else "no end record (cut short)"),
            ("reports", str(len(model.casualties)))]
    if model.score:
        rows.append(("score", f"{model.score.get('total')} points, {model.score.get('matched')} matched, "
                              f"{model.score.get('rejected')} rejected"))
    return '<table id="summary">' + "".join(f"<tr><th>{escape(k)}</th><td>{escape(str(v))}</td></tr>"
                                            for k, v in rows) + "</table>"


def _value(v: Any) -> str:
    if isinstance(v, dict) and "value" in v:
        return f"{v['value']}" + (f" ({v['time_ago']} s ago)" if "time_ago" in v else "")
    if isinstance(v, dict) and "latitude" in v:
        return f"{v['latitude']:.7f}, {v['longitude']:.7f}"
    return str(v)


def _casualty(c: CasualtyView, pulse: Callable, breathing: Callable, skeleton: Callable) -> str:
    points = (c.points or {}).get("points", {})
    bonus = (c.points or {}).get("bonus", {})
    out = [f'<div class="casualty" id="casualty-{c.casualty_id}" data-casualty-id="{c.casualty_id}">',
           f"<h3>Casualty {c.casualty_id}" + (f" (track {c.track})" if c.track is not None else "") +
           (f" &mdash; matched to {escape(str(c.points.get('casualty')))}" if c.points else "") +
           (f' &mdash; <span class="points">{c.points.get("total")} points</span>' if c.points else "") + "</h3>"]
    rows = []
    for key, v in c.body.items():
        if key in ("team", "system"):
            continue
        pts = points.get(key)
        rows.append(f"<tr><th>{escape(key)}</th><td>{escape(_value(v))}</td>"
                    f"<td>{'+' + str(pts) if pts else ('0' if key in points else '')}</td></tr>")
    if c.truth is not None and c.site_xy is not None:
        d = ((c.site_xy[0] - c.truth["x"]) ** 2 + (c.site_xy[1] - c.truth["y"]) ** 2) ** 0.5
        rows.append(f"<tr><th>location error</th><td>{d:.2f} m from the truth (scores within 2 m)</td><td></td></tr>")
    if bonus:
        rows.append(f"<tr><th>bonus</th><td>{escape(', '.join(f'{k} +{v}' for k, v in bonus.items()))}</td>"
                    "<td></td></tr>")
    for field_name, why in sorted((c.notes.get("missing") or {}).items()):
        rows.append(f"<tr><th>{escape(field_name)}</th><td class='nr'>not reported: {escape(str(why))}</td><td></td></tr>")
    out.append("<table class='report'><tr><th>field (as sent)</th><th>value</th><th>points</th></tr>" +
               "".join(rows) + "</table>")
    failures = c.notes.get("failures") or []
    if failures:
        out.append("<p>Failures: " + "; ".join(escape(str(f)) for f in failures) + "</p>")
    out.append('<div class="evidence">')
    out.append(_tag(c))
    out.append(_face(c, pulse))
    out.append(_chest(c, breathing))
    out.append(_multiview(c, skeleton))
    out.append("</div></div>")
    return "\n".join(out)


def _frames(ev: dict[str, Any], what: str) -> str:
    return "".join(f"<figure>{_img(f['jpeg'], 'image/jpeg', what, 'frame')}"
                   f"<figcaption>{escape(what)}, {f['t_s']:.1f} s</figcaption></figure>" for f in ev.get("frames", []))


def _tag(c: CasualtyView) -> str:
    ev = c.evidence.get("tag")
    if not ev or "jpeg" not in ev:
        why = c.notes.get("id_source")
        return "<div><b>Tag</b>" + _nr("tag crop" + (f" (id from {why})" if why and why != "tag" else "")) + "</div>"
    return (f"<div><b>Tag</b><figure>{_img(ev['jpeg'], 'image/jpeg', 'tag crop', 'tag')}"
            f"<figcaption>tag {ev.get('tag_id')} read at {ev.get('t', 0):.1f} s</figcaption></figure></div>")


def _window_notes(c: CasualtyView, window: str) -> dict[str, Any]:
    return (c.notes.get("windows") or {}).get(window) or {}


def _reported(c: CasualtyView, key: str) -> float | None:
    v = c.body.get(key)
    return float(v["value"]) if isinstance(v, dict) and isinstance(v.get("value"), (int, float)) else None


def _face(c: CasualtyView, pulse: Callable) -> str:
    ev = c.evidence.get("face")
    out = ["<div><b>Face window: heart rate</b>"]
    if not ev:
        return out[0] + _nr("face frames and pulse") + "</div>"
    out.append(f'<div class="evidence">{_frames(ev, "face")}</div>' if ev.get("frames") else _nr("face frame"))
    series = ev.get("signals") or {}
    if {"pulse", "pulse_t_s", "spectrum_bpm", "spectrum_power"} <= set(series):
        out.append(_img(pulse(series, _reported(c, "hr")), "image/png", "pulse and spectrum", "plot"))
    else:
        out.append(_nr("pulse signal (the skill found no skin, or the clip was too short)"))
    why = (_window_notes(c, "face").get("reasons") or {}).get("hr")
    if why:
        out.append(f"<p>No heart rate: {escape(why)}</p>")
    return "".join(out) + "</div>"


def _chest(c: CasualtyView, breathing: Callable) -> str:
    ev = c.evidence.get("chest")
    out = ["<div><b>Chest window: respiration</b>"]
    if not ev:
        return out[0] + _nr("chest frames and breathing waveform") + "</div>"
    out.append(f'<div class="evidence">{_frames(ev, "chest")}</div>' if ev.get("frames") else _nr("chest frame"))
    series = ev.get("series") or {}
    diag = _window_notes(c, "chest").get("diagnostics") or {}
    removed = diag.get("removed_spans_s")
    if {"motion_t_s", "motion_px", "spectrum_bpm", "spectrum_power"} <= set(series):
        out.append(_img(breathing(series, removed or [], _reported(c, "rr")), "image/png",
                        "breathing waveform and spectrum", "plot"))
    else:
        out.append(_nr("breathing waveform"))
    if removed is None:
        out.append(_nr("spans removed for body motion"))
    else:
        out.append(f"<p>{len(removed)} span(s) removed for body motion: "
                   f"{escape(', '.join(f'{a:.1f}-{b:.1f} s' for a, b in removed)) or 'none'}</p>")
    reasons = _window_notes(c, "chest").get("reasons") or {}
    for key, why in sorted(reasons.items()):
        out.append(f"<p>No {escape(key)}: {escape(str(why))}</p>")
    return "".join(out) + "</div>"


def _multiview(c: CasualtyView, skeleton: Callable) -> str:
    ev = c.evidence.get("multiview")
    out = ["<div><b>Multi-view window: limbs</b>"]
    if not ev:
        return out[0] + _nr("multi-view frames and skeleton") + "</div>"
    out.append(f'<div class="evidence">{_frames(ev, "view")}</div>' if ev.get("frames") else _nr("view frames"))
    diag = _window_notes(c, "multiview").get("diagnostics") or {}
    points, limbs = diag.get("skeleton"), diag.get("limbs") or {}
    if isinstance(points, list) and any(p is not None for p in points):
        out.append(_img(skeleton(points, limbs, ev.get("views") or []), "image/png", "triangulated skeleton", "plot"))
    else:
        out.append(_nr("triangulated skeleton"))
    details = diag.get("details") or {}
    if limbs:
        rows = []
        for limb, verdict in limbs.items():
            d = details.get(limb) or {}
            views = ", ".join(f"{j.get('joint')} {j.get('inliers')}/{j.get('candidates')}" for j in d.get("joints", []))
            rows.append(f"<tr data-limb='{escape(limb)}'><td>{escape(limb)}</td><td>{escape(str(verdict))}</td>"
                        f"<td>{escape(str(d.get('reason', '')))}</td><td>{escape(views)}</td></tr>")
        out.append(f"<p>{diag.get('views', '?')} views triangulated</p><table class='limbs'><tr><th>limb</th>"
                   "<th>verdict</th><th>why</th><th>views used per joint (inliers/candidates)</th></tr>" +
                   "".join(rows) + "</table>")
    else:
        out.append(_nr("limb verdicts"))
    return "".join(out) + "</div>"
