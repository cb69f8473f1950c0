"""People detection running beside the mission, choosing whom to inspect, and reading the AprilTag."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from hardware.frames import CameraFrame
from mission.behaviours.base import MissionBehaviour
from mission.context import MissionContext
from mission.debrief.evidence import tag_crop
from mission.debrief.record import tag_event
from mission.registry import FALLBACK_ID_BASE, CasualtyRecord
from mission.skill_executor import SkillJob
from skills.identification import TagVote, read_tags
from skills.navigation.gimbal_tracking import HipTracker


class DetectPeople(MissionBehaviour):
    """Every tick: fold the perception service's new detections into the casualty tracks. Never finishes.

    Scanning and detection run on the perception worker (``mission.perception``); this only collects.
    """

    def update(self) -> Status:
        detections = self.ctx.perception.poll(self.now, tentative=bool(self.ctx.registry.tentative()))
        if detections is not None:
            for track in self.ctx.registry.update(detections, self.now):
                self.ctx.journal({"t": round(self.now, 3), "event": "track_confirmed", "track": track.track_id,
                                  "odom": [round(track.x, 2), round(track.y, 2)]})
        n = sum(t.confirmed for t in self.ctx.registry.tracks)
        self.feedback_message = f"{n} people tracked"
        return Status.RUNNING


class SelectCasualty(MissionBehaviour):
    """Pick the nearest confirmed casualty not yet inspected and open its record."""

    WRITES = ("target",)

    def update(self) -> Status:
        pending = self.ctx.registry.pending()
        if not pending:
            self.feedback_message = "no casualty waiting"
            return Status.FAILURE
        pose = self.ctx.devices.base.odom_pose()
        track = min(pending, key=lambda t: (math.hypot(t.x - pose.x, t.y - pose.y), t.track_id))
        track.state = "inspecting"
        track.record = CasualtyRecord(track_id=track.track_id, position_odom=(track.x, track.y), observed_at=self.now)
        self.bb.set("target", track.track_id)
        self.feedback_message = f"track {track.track_id} at ({track.x:.1f}, {track.y:.1f})"
        return Status.SUCCESS


def release_gimbal(ctx: MissionContext) -> None:
    """Stop the gimbal and zoom out: what every behaviour that aimed it leaves behind when it ends."""
    ctx.devices.gimbal.command_rates(0.0, 0.0, 0.0)
    ctx.devices.gimbal_camera.set_zoom(1.0)


def aim_gimbal(ctx: MissionContext, tracker: HipTracker, point_odom: np.ndarray, joint: str | None = None) -> str:
    """One gimbal command toward ``joint`` as ARKit tracks it, or toward an odometry point when it does not.

    Returns which measurement steered ("arkit" or "map").
    """
    reading = ctx.devices.arkit.read()
    measured = reading.joints_in_camera.get(joint) if joint else None
    source = "arkit"
    if measured is None:
        cam_to_odom = reading.camera_to_world
        measured = np.linalg.inv(cam_to_odom)[:3, :] @ np.append(point_odom, 1.0)
        source = "map"
    cmd = tracker.command(measured, ctx.devices.gimbal.joint_angles().yaw, reading.stamp)
    ctx.devices.gimbal.command_rates(cmd.roll_rate, cmd.pitch_rate, cmd.yaw_rate)
    return source


class TagReader:
    """Fetches the gimbal camera's newest frame at ``rate_hz``, decodes it on the tag worker, votes on the tag.

    Only a frame that is due is fetched, so the camera renders (or decodes) nothing the reader would drop;
    decoding runs off the tick, and its result is counted at the next poll.
    """

    def __init__(self, ctx: MissionContext, near_xy: tuple[float, float], rate_hz: float) -> None:
        self.ctx, self.period = ctx, 1.0 / rate_hz
        self.vote = TagVote(near_xy=near_xy)
        self._last = -math.inf
        self._job: SkillJob | None = None
        self._frame: CameraFrame | None = None
        self.seen: dict[int, tuple[CameraFrame, tuple[tuple[float, float], ...]]] = {}  # id -> last frame, corners
        ctx.devices.gimbal_camera.read_new(max_frames=0, consumer="tags")

    def poll(self) -> int | None:
        """Count a finished decode, start the next if a frame is due; the confirmed tag id so far, if any."""
        if self._job is not None and self._job.done:
            try:
                sightings = self._job.result()
                self.vote.add(sightings)
                for sighting in sightings:
                    if sighting.corners and self._frame is not None:
                        self.seen[sighting.tag_id] = (self._frame, sighting.corners)
            except Exception as exc:  # a decoder error costs one frame
                self.ctx.journal({"t": round(self.ctx.clock.now(), 3), "event": "tag_decode_error", "error": str(exc)})
            self._job = None
        now = self.ctx.clock.now()
        if self._job is None and now - self._last >= self.period - 1e-6:
            frames = self.ctx.devices.gimbal_camera.read_new(max_frames=1, consumer="tags")
            if frames:
                self._job = self.ctx.workers.tags.submit(read_tags, frames[-1])
                self._frame = frames[-1]
                self._last = now
        return self.vote.decided()

    def journal_crop(self, tag: int, track: int) -> None:
        """Journal the crop of the last frame ``tag`` was read in (for the debrief); a small image's crop is
        cheap enough for the tick."""
        if tag in self.seen:
            self.ctx.journal(tag_event(self.ctx.clock.now(), track, tag, tag_crop(*self.seen[tag])))

    def close(self) -> None:
        """Drop a decode still queued."""
        if self._job is not None:
            self._job.cancel()


class ReadTag(MissionBehaviour):
    """Point the zoomed gimbal camera at the ground beside the casualty and decode its tag36h11 id.

    Succeeds when one id near the casualty has been read twice; fails with the reason after
    ``identify_s`` seconds on the clock.
    """

    READS = ("target",)
    AIM_OFFSETS_M = (0.0, 0.7, -0.7)
    ZOOM = 1.8  # below the close-up zooms: the camera films the ground around the body
    READ_HZ = 5.0

    def initialise(self) -> None:
        track = self.ctx.registry.track(self.bb.get("target"))
        self._start = self.now
        self._reader = TagReader(self.ctx, (track.x, track.y), self.READ_HZ)
        self._tracker = HipTracker(yaw_limit_rad=self.ctx.devices.gimbal.yaw_limit)
        self._centre = np.array([track.x, track.y, 0.0])
        self.ctx.devices.gimbal_camera.set_zoom(self.ZOOM)

    def _aim_point(self) -> np.ndarray:
        """Sweep the aim across the casualty so a tag on either side comes into the zoomed view."""
        pose = self.ctx.devices.base.odom_pose()
        to_casualty = self._centre[:2] - np.array([pose.x, pose.y])
        lateral = np.array([-to_casualty[1], to_casualty[0]]) / max(np.linalg.norm(to_casualty), 1e-6)
        phase = int((self.now - self._start) / 2.0) % len(self.AIM_OFFSETS_M)
        return self._centre + np.append(lateral * self.AIM_OFFSETS_M[phase], 0.0)

    def update(self) -> Status:
        aim_gimbal(self.ctx, self._tracker, self._aim_point())
        tag = self._reader.poll()
        rec = self.record()
        if tag is not None and rec is not None:
            if tag in self.ctx.registry.used_ids():
                return self._already_known(tag)
            rec.casualty_id, rec.id_source = tag, "tag"
            self.feedback_message = f"tag {tag}"
            self._reader.journal_crop(tag, rec.track_id)
            return Status.SUCCESS
        if self.now - self._start >= self.ctx.params.windows.identify_s:
            seen = dict(self._reader.vote.counts)
            detail = f" (reads {seen})" if seen else ""
            return self.fail(f"no tag read in {self.ctx.params.windows.identify_s:.0f} s{detail}")
        self.feedback_message = f"looking for the tag ({self.now - self._start:.0f} s)"
        return Status.RUNNING

    def _already_known(self, tag: int) -> Status:
        """A tag read twice near this track already names another record: most likely the same body.

        Both reads lay within the vote's radius of their track, so two tracks sharing a tag are at most twice
        that radius apart; within it the tag is the casualty's identity, and the track is a second fragment
        of the casualty already inspected (the inspection is not spent again). Farther apart, the read is
        doubtful and this track goes on under its own id.
        """
        registry = self.ctx.registry
        track, owner = registry.track(self.bb.get("target")), registry.owner_of(tag)
        if owner is not None:
            apart = math.hypot(track.x - owner.x, track.y - owner.y)
            if apart <= 2.0 * self._reader.vote.max_distance_m:
                registry.merge(track.track_id, owner.track_id)
                self.ctx.journal({"t": round(self.now, 3), "event": "track_merged", "track": track.track_id,
                                  "into": owner.track_id, "casualty_id": tag, "by": "tag", "apart_m": round(apart, 2)})
                return self.fail(f"tag {tag} is casualty {tag}'s, {apart:.1f} m away: the same body, not inspected again")
        return self.fail(f"tag {tag} was already reported for another casualty")

    def pause(self) -> None:
        """Stop the identification clock and the gimbal while the mission is paused."""
        self._paused_at = self.now
        self.ctx.devices.gimbal.command_rates(0.0, 0.0, 0.0)

    def resume(self) -> None:
        """The search gets back the time the pause took."""
        self._start += self.now - self._paused_at

    def terminate(self, new_status: Status) -> None:
        self._reader.close()
        release_gimbal(self.ctx)


class WatchForTag(MissionBehaviour):
    """During the multi-view walk, keep reading tags if identification fell back to the track id.

    The body can hide the tag from the stand-off point; from the polygon's far side it is usually in view.
    A tag read here replaces the track id before the report is sent. Never finishes.
    """

    READS = ("target",)
    READ_HZ = 2.0

    def initialise(self) -> None:
        track = self.ctx.registry.track(self.bb.get("target"))
        self._reader = TagReader(self.ctx, (track.x, track.y), self.READ_HZ)

    def terminate(self, new_status: Status) -> None:
        self._reader.close()

    def update(self) -> Status:
        rec = self.record()
        if rec is None or rec.id_source == "tag":
            self.feedback_message = "identified by tag"
            return Status.RUNNING
        tag = self._reader.poll()
        if tag is not None and tag not in self.ctx.registry.used_ids():
            rec.casualty_id, rec.id_source = tag, "tag"
            rec.reasons.pop("casualty_id", None)
            self.ctx.journal({"t": round(self.now, 3), "event": "tag_read_late", "track": rec.track_id, "tag": tag})
            self._reader.journal_crop(tag, rec.track_id)
            self.feedback_message = f"tag {tag} read on the walk"
        else:
            self.feedback_message = "looking for the tag"
        return Status.RUNNING


class UseTrackId(MissionBehaviour):
    """Fallback identity: the track id, offset past the tag range, and the reason it was needed."""

    READS = ("target", "failure")

    def update(self) -> Status:
        rec = self.record()
        if rec is None:
            return self.fail("no casualty selected")
        track = self.ctx.registry.track(self.bb.get("target"))
        if track.state == "merged":
            return self.fail(f"track {track.track_id} is part of track {track.merged_into}'s casualty")
        rec.casualty_id, rec.id_source = FALLBACK_ID_BASE + rec.track_id, "track"
        failure = self.bb.get("failure") if self.bb.exists("failure") else None
        rec.reasons["casualty_id"] = f"track id used: {failure.reason if failure else 'no tag read'}"
        self.feedback_message = f"casualty_id {rec.casualty_id} (track)"
        return Status.SUCCESS
