"""Real-time refinement (Sec. 4.3): a raw capture played at its frame rate through the kinematic
estimator and the policy, one frame at a time (``hoic live raw/<obj>/<cap>``).

Two threads, one per core: the *tracker* thread takes each frame when the camera would deliver
it (capture time t0 + i / fps; a third, light *decoder* thread reads the PNG files ahead, standing
in for a camera that hands over raw buffers), segments it and tracks hand and object
(``LiveTracker``: the tracking stage's own per-frame estimator, ``hoic.tracking.track.FrameTracker``,
so its poses are those of ``hoic track`` for the same frames; object poses put into the canonical
mesh frame of the object model as ``canonical.write_kinematic`` does); the *refiner* thread pushes
every tracked frame into a ``hoic.refine.offline.StreamingRefiner`` and takes the refined frames out. Per
refined frame the delay is its emission time minus its capture time: the N-frame lookahead
(N / fps) plus tracking and refinement of the newest frame.
Frames before the tracker has found both hand and object are not refined (counted as ``waiting``).

``LiveStats``: fps (refined frames per second of wall time from the first capture to the last
emission; at most the capture's rate in real-time mode), delay statistics (ms), per-stage
milliseconds per frame, resets, and the processing latency (from taking up frame t + N to emitting
refined frame t): when the pipeline keeps up with the frame rate, delay = N / fps + processing;
when it does not, frames queue up and the delay grows with the capture's length.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import hoic.tracking  # noqa: F401  (first: one OpenMP thread for open3d, before torch loads OpenMP)
from hoic.capture import Capture, CaptureError, load_object_yaml
from hoic.learn.train import policy_config
from hoic.refine.offline import RefinedFrame, StreamingRefiner, refinement_env

log = logging.getLogger(__name__)


class LiveTracker:
    """Per-frame kinematic estimator over one capture: ``hoic.tracking.track.FrameTracker`` (the
    estimator ``track_capture`` runs), with object poses in the canonical mesh frame (what
    ``hoic.object.canonical.write_kinematic`` makes of ``track_capture``'s output).

    Args:
        capture: the raw capture (its intrinsics and world frame).
        object_meta: object.yaml (colour hints, depth range).
        canonical_from_local: (4, 4) this capture's object frame in the canonical mesh frame
            (``work/<obj>/object/frames.json``); None = identity.
        seed / tracking: the top-level seed and the ``tracking`` config section.
    """

    def __init__(
        self, capture: Capture, object_meta: dict, canonical_from_local=None, *, seed: int = 0, **tracking
    ):
        from hoic.object.canonical import canonical_object_pose
        from hoic.tracking.track import FrameTracker

        self._canonical = canonical_object_pose
        self.capture = capture
        self.tracker = FrameTracker.from_config(capture, object_meta, seed=seed, tracking=tracking)
        self.world_from_camera = self.tracker.world_from_camera
        self.size = (self.tracker.width, self.tracker.height)
        self.local_from_canon = np.linalg.inv(
            np.eye(4) if canonical_from_local is None else np.asarray(canonical_from_local, float)
        )

    def downsample(self, img: np.ndarray) -> np.ndarray:
        return self.tracker.downsample(img)

    def step(self, color: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
        """Track one frame (processing resolution): hand pose (26,) world and object pose (7,) in the
        canonical frame, each None until first found (lost frames hold the last good pose);
        lost = either is lost in this frame."""
        r = self.tracker.step(color, depth)
        op = None if r.object_pose is None else self._canonical(r.object_pose, self.local_from_canon)
        return r.hand_pose, op, r.lost


@dataclass
class LiveStats:
    frames: int  # captured frames played
    refined: int  # refined frames emitted
    waiting: int  # frames before hand and object were found
    fps: float
    delay_ms_mean: float
    delay_ms_p95: float
    delay_ms_max: float
    track_ms: float  # per frame, tracker thread (segmentation + object + hand tracking)
    decode_ms: float  # per frame, the player's decoder thread (PNG files -> arrays, downsampling)
    refine_ms: float  # per frame, refiner thread (push)
    resets: int
    lookahead_ms: float  # N / fps, the part of the delay that waiting for future frames costs
    processing_ms: float  # mean time from taking up frame t + N to emitting refined frame t

    def line(self) -> str:
        return (
            f"{self.refined} refined frames at {self.fps:.1f} FPS; delay mean {self.delay_ms_mean:.0f} ms, "
            f"p95 {self.delay_ms_p95:.0f} ms, max {self.delay_ms_max:.0f} ms "
            f"(lookahead {self.lookahead_ms:.0f} ms + processing {self.processing_ms:.0f} ms "
            "when keeping up); "
            f"tracking {self.track_ms:.1f} ms/frame (decoding {self.decode_ms:.1f} ms/frame beside it), "
            f"refinement {self.refine_ms:.1f} ms/frame; "
            f"{self.resets} resets; {self.waiting} frames before the hand and object were found"
        )


def run_live(
    capture_dir: str | os.PathLike,
    object_dir: str | os.PathLike,
    policy: str | os.PathLike,
    *,
    config: dict,
    realtime: bool = True,
    max_frames: int = 0,
    log_every: float = 2.0,
    on_frame=None,
) -> LiveStats:
    """Play ``capture_dir`` through tracker + policy; returns the statistics.

    Args:
        object_dir: work/<obj>/object (object.xml; frames.json for the capture's canonical frame).
        policy: the exported policy; its simulation is its bundle's (``policy_config``).
        config: the pipeline configuration (sections seed, tracking, package, refine).
        realtime: deliver frames at the capture's rate (False: as fast as the tracker goes).
        max_frames: > 0 plays only the first frames.
        log_every: seconds between status lines.
        on_frame: optional callback(RefinedFrame, delay_s) in the refiner thread.
    """
    import torch

    cap = Capture.open(capture_dir)
    object_dir = Path(object_dir)
    meta = load_object_yaml(cap.path.parent)
    frames_json = object_dir / "frames.json"
    canon = None
    if frames_json.is_file():
        from hoic.object.canonical import read_frames

        canon = read_frames(object_dir)["canonical_from_local"].get(cap.name)
        if canon is None:
            raise CaptureError(
                [
                    f"{frames_json}: no canonical frame for capture {cap.name!r} (the object stage "
                    "registers every capture of the object; re-run it with this capture)"
                ]
            )
    rcfg = config["refine"]
    torch.set_num_threads(max(1, int(rcfg["torch_threads"])))
    fps = float(cap.intrinsics.fps)
    T = len(cap) if max_frames <= 0 else min(len(cap), max_frames)
    tracker = LiveTracker(cap, meta, canon, seed=config["seed"], **config["tracking"])
    sections = policy_config(policy)
    refiner = StreamingRefiner(
        object_dir / "object.xml",
        policy,
        fps,
        table_height=config["package"]["table_height"],
        **{**sections, "env": refinement_env(
            sections["env"], rcfg["object_controller_hz"], rcfg["object_controller_updates"])},  # fmt: skip
        reset_on_deviation=rcfg["reset_on_deviation"],
        num_threads=rcfg["num_threads"],
        name=f"live {cap.path}",
    )
    q: queue.Queue = queue.Queue()
    capture_time = np.full(T, np.nan)
    read_time = np.full(T, np.nan)  # when the tracker thread took the frame up
    first_tracked: list[int] = []
    track_s = [0.0]
    errors: list[BaseException] = []

    # The player: a camera hands over raw buffers, so decoding the capture's PNG files is the
    # playback's cost, not the pipeline's. A decoder thread reads ahead (OpenCV's decoder releases
    # the GIL) into a short queue; frame i is handed to the tracker at its capture time.
    decoded: queue.Queue = queue.Queue(maxsize=8)
    decode_s = [0.0]

    def decode():
        try:
            for i in range(T):
                ts = time.perf_counter()
                item = (tracker.downsample(cap.color(i)), tracker.downsample(cap.depth(i)))
                decode_s[0] += time.perf_counter() - ts
                decoded.put(item)
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            errors.append(e)
            decoded.put(None)

    def produce():
        try:
            t0 = time.perf_counter()
            for i in range(T):
                due = t0 + i / fps
                if realtime and (wait := due - time.perf_counter()) > 0:
                    time.sleep(wait)
                frame = decoded.get()
                if frame is None:
                    return
                read_time[i] = time.perf_counter()
                capture_time[i] = due if realtime else read_time[i]
                ts = time.perf_counter()
                hp, op, _ = tracker.step(*frame)
                track_s[0] += time.perf_counter() - ts
                if hp is not None and op is not None:
                    if not first_tracked:
                        first_tracked.append(i)
                    q.put((hp, op))
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            errors.append(e)
        finally:
            q.put(None)

    emitted: list[tuple[int, float]] = []
    refine_s = 0.0
    last_log = time.perf_counter()
    threading.Thread(target=decode, name="hoic-live-decoder", daemon=True).start()
    thread = threading.Thread(target=produce, name="hoic-live-tracker", daemon=True)
    thread.start()

    def take(out: list[RefinedFrame]) -> None:
        now = time.perf_counter()
        for f in out:
            k = first_tracked[0] + f.index  # capture frame of this refined frame
            emitted.append((k, now))
            if on_frame is not None:
                on_frame(f, now - capture_time[k])

    try:
        while (item := q.get()) is not None:
            ts = time.perf_counter()
            out = refiner.push(*item)
            refine_s += time.perf_counter() - ts
            take(out)
            if time.perf_counter() - last_log > log_every and emitted:
                last_log = time.perf_counter()
                d = [1e3 * (t - capture_time[k]) for k, t in emitted[-30:]]
                log.info(
                    "live %s: frame %d/%d, delay %.0f ms (last 30 mean), %d resets",
                    cap.name,
                    emitted[-1][0],
                    T,
                    float(np.mean(d)),
                    refiner.num_resets,
                )
        thread.join()
        if errors:
            raise errors[0]
        if refiner.received >= 2:
            ts = time.perf_counter()
            take(refiner.finish())
            refine_s += time.perf_counter() - ts
    finally:
        refiner.close()
    if not emitted:
        raise CaptureError([f"{cap.path}: the tracker never found both hand and object in {T} frames"])
    ks = np.array([k for k, _ in emitted])
    delays = 1e3 * (np.array([t for _, t in emitted]) - capture_time[ks])
    # the frames after the stream ended wait for no future frame: leave them out of the delay
    live = ks <= ks.max() - refiner.N
    d = delays[live] if live.any() else delays
    # processing latency: from taking up the frame that completes a frame's lookahead to its output
    after = ks[live & (ks >= 1)] + refiner.N
    proc = 1e3 * (np.array([t for _, t in emitted])[live & (ks >= 1)] - read_time[after])
    wall = max(t for _, t in emitted) - np.nanmin(capture_time)
    return LiveStats(
        frames=T,
        refined=len(emitted),
        waiting=first_tracked[0],
        fps=len(emitted) / max(wall, 1e-9),
        delay_ms_mean=float(d.mean()),
        delay_ms_p95=float(np.percentile(d, 95)),
        delay_ms_max=float(d.max()),
        track_ms=1e3 * track_s[0] / T,
        decode_ms=1e3 * decode_s[0] / T,
        refine_ms=1e3 * refine_s / max(len(emitted), 1),
        resets=refiner.num_resets,
        lookahead_ms=1e3 * refiner.N / fps,
        processing_ms=float(np.nanmean(proc)) if proc.size else float("nan"),
    )
