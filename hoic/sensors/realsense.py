"""Intel RealSense .bag (SR300, D4xx as the RealSense Viewer records them): librealsense's ROS1 bag
layout, read with ``rosbags``.

Layout (librealsense src/media/ros/ros_file_format.h): /file_version; per stream
/device_0/sensor_<s>/<Stream>_<i>/image/data (sensor_msgs/Image), .../info/camera_info
(sensor_msgs/CameraInfo, K row-major), .../tf/<ref> (geometry_msgs/Transform: the extrinsics from
the reference stream to this one, p_stream = R p_ref + t, metres); the depth sensor's depth unit in
/device_0/sensor_<s>/option/Depth Units/value ("Depth_Units" in newer files; metres per unit).

Not open3d's ``RSBagReader``: on bags written by librealsense 2.55 itself and by rosbags it never
returned the frame numbered 0 (tests/test_import.py pins this), now and then returned a colour frame
with the previous depth frame (it reads through an rs2::pipeline, whose frame sets repeat a stream's
last frame when the new one is late; which frames, varied from run to run on a busy machine), and
its timestamps ran ahead of the frames' own (the playback position at the time of reading).
Here every Image message is read, colour and depth are paired by their header timestamps
(``pair_by_time``) and depth is registered to the colour camera with the recording's intrinsics and
extrinsics (``register_depth``; tests/test_import.py checks it against librealsense's align).
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np

from hoic.capture import CaptureError, Intrinsics
from hoic.sensors import DEFAULT_MAX_DT, Recording, pair_by_time, pairing_notes

IMAGE_TOPIC = re.compile(r"^/device_0/sensor_(\d+)/(Color|Depth)_(\d+)/image/data$")
COLOR_ENCODINGS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True)}
DEPTH_ENCODINGS = ("mono16", "16uc1")


def open_bag(path: Path, depth_scale: float | None = None, max_dt: float = DEFAULT_MAX_DT) -> Recording:
    try:
        from rosbags.rosbag1 import Reader, ReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise CaptureError(
            [f"{path}: reading a RealSense .bag needs rosbags (pip install rosbags)"]
        ) from None
    typestore = get_typestore(Stores.ROS1_NOETIC)
    try:
        with Reader(path) as bag:
            topics = {c.topic: c for c in bag.connections}
            color, depth = _stream(path, topics, "Color"), _stream(path, topics, "Depth")
            cam_c = _camera_info(path, bag, typestore, topics, color)
            cam_d = _camera_info(path, bag, typestore, topics, depth)
            units = 1.0 / depth_scale if depth_scale else _depth_units(path, bag, typestore, topics, depth)
            c_from_d = _extrinsics(path, bag, typestore, topics, color, depth)
            tc, td = (
                np.array([_stamp(raw) for _, _, raw in bag.messages(connections=[topics[_topic(s)]])])
                for s in (color, depth)
            )
    except ReaderError as e:
        raise CaptureError([f"{path}: truncated or damaged .bag ({_why(e)})"]) from None
    for t, stream in ((tc, color), (td, depth)):
        if not len(t):
            raise CaptureError([f"{path}: no {stream[0]} frames in {_topic(stream)}"])
    pairs = sorted(pair_by_time(tc, td, max_dt), key=lambda p: tc[p[0]])  # in time, not message, order
    cname, dname = f"{color[0]}_{color[2]}", f"{depth[0]}_{depth[2]}"
    paired_c, paired_d = {i for i, _ in pairs}, {j for _, j in pairs}
    dropped = [
        f"{cname} frame {i} (t = {tc[i]:.6f} s): no depth frame within {max_dt * 1e3:g} ms"
        for i in range(len(tc))
        if i not in paired_c
    ] + [
        f"{dname} frame {j} (t = {td[j]:.6f} s): no colour frame within {max_dt * 1e3:g} ms"
        for j in range(len(td))
        if j not in paired_d
    ]
    K_c, (w, h) = cam_c[0], cam_c[1]
    intr = Intrinsics(w, h, K_c[0, 0], K_c[1, 1], K_c[0, 2], K_c[1, 2], float(f"{1.0 / units:.6g}"))
    notes = pairing_notes(tc, td, pairs, max_dt)
    notes += [
        f"{s} stream ignored"
        for s in sorted({_name(m) for m in topics if IMAGE_TOPIC.match(m)} - {cname, dname})
    ]
    for name, (_, _, model, coeffs) in ((cname, cam_c), (dname, cam_d)):
        if np.any(coeffs):
            k = np.round(coeffs, 4).tolist()
            notes.append(f"{name}: {model} distortion {k} ignored (the raw format is pinhole)")
    cameras = {"Color": cam_c[:2], "Depth": cam_d[:2]}
    frames = _pairs(path, {"Color": color, "Depth": depth}, pairs, tc, cameras, c_from_d, units)
    return Recording(
        path, "RealSense .bag", intr, _topic(color, "info/camera_info"), frames, dropped, notes, max_dt
    )


def _topic(stream: tuple, leaf: str = "image/data") -> str:
    kind, sensor, index = stream
    return f"/device_0/sensor_{sensor}/{kind}_{index}/{leaf}"


def _name(topic: str) -> str:
    m = IMAGE_TOPIC.match(topic)
    return f"{m.group(2)}_{m.group(3)}"


def _stream(path: Path, topics: dict, kind: str) -> tuple[str, int, int]:
    """(kind, sensor, index) of the first stream of a kind."""
    found = sorted(
        (int(m.group(1)), int(m.group(3)))
        for t in topics
        if (m := IMAGE_TOPIC.match(t)) and m.group(2) == kind
    )
    if not found:
        have = sorted({_name(t) for t in topics if IMAGE_TOPIC.match(t)}) or ["none"]
        what = "colour" if kind == "Color" else "depth"
        raise CaptureError(
            [f"{path}: no {what} stream (no /device_0/sensor_N/{kind}_M/image/data topic; image streams: "
             f"{', '.join(have)}): the import needs colour and depth"]
        )  # fmt: skip
    return (kind, *found[0])


def _first(path: Path, bag, typestore, topics: dict, topic: str, what: str):
    if topic not in topics:
        raise CaptureError([f"{path}: no {topic} ({what})"])
    conn = topics[topic]
    for _, _, raw in bag.messages(connections=[conn]):
        try:
            return typestore.deserialize_ros1(raw, conn.msgtype)
        except Exception as e:  # noqa: BLE001 - any undecodable message is one finding
            raise CaptureError([f"{path}: {topic}: unreadable {conn.msgtype} ({e})"]) from None
    raise CaptureError([f"{path}: {topic} has no message ({what})"])


def _camera_info(path: Path, bag, typestore, topics: dict, stream: tuple):
    """(K 3x3, (width, height), distortion model, coefficients) of a stream."""
    topic = _topic(stream, "info/camera_info")
    ci = _first(path, bag, typestore, topics, topic, f"the {stream[0]} stream's intrinsics")
    K = np.asarray(ci.K, float).reshape(3, 3)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and ci.width > 0 and ci.height > 0):
        raise CaptureError(
            [f"{path}: {topic}: uncalibrated camera (fx = {K[0, 0]:g}, {ci.width}x{ci.height})"]
        )
    return K, (int(ci.width), int(ci.height)), ci.distortion_model, np.asarray(ci.D, float)


def _depth_units(path: Path, bag, typestore, topics: dict, depth: tuple) -> float:
    """Metres per depth unit: the depth sensor's 'Depth Units' option."""
    base = f"/device_0/sensor_{depth[1]}/option"
    for name in ("Depth Units", "Depth_Units"):
        if f"{base}/{name}/value" in topics:
            units = float(_first(path, bag, typestore, topics, f"{base}/{name}/value", "the depth unit").data)
            if units > 0:
                return units
            raise CaptureError([f"{path}: {base}/{name}/value: depth unit {units:g} m is not positive"])
    raise CaptureError([f"{path}: no {base}/Depth Units/value (the depth unit): give --depth-scale"])


def _extrinsics(path: Path, bag, typestore, topics: dict, color: tuple, depth: tuple) -> np.ndarray:
    """colour_from_depth (4x4, metres) from the two streams' transforms to their common reference."""
    from scipy.spatial.transform import Rotation

    T = {}
    for stream in (color, depth):
        prefix = _topic(stream, "tf/")
        tfs = sorted(t for t in topics if t.startswith(prefix))
        if not tfs:
            raise CaptureError([f"{path}: no {prefix}<ref> (the {stream[0]} stream's extrinsics)"])
        tf = _first(path, bag, typestore, topics, tfs[0], f"the {stream[0]} stream's extrinsics")
        q, p = tf.rotation, tf.translation
        M = np.eye(4)
        M[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        M[:3, 3] = [p.x, p.y, p.z]
        T[stream[0]] = (tfs[0].rsplit("/", 1)[1], M)
    if T["Color"][0] != T["Depth"][0]:
        raise CaptureError(
            [f"{path}: colour and depth extrinsics refer to different streams (tf/{T['Color'][0]}, "
             f"tf/{T['Depth'][0]})"]
        )  # fmt: skip
    return T["Color"][1] @ np.linalg.inv(T["Depth"][1])


def _stamp(raw) -> float:
    """The header time of a serialised sensor_msgs/Image (s)."""
    _, sec, nsec = struct.unpack_from("<III", raw, 0)
    return sec + nsec * 1e-9


def _image(raw, stream: tuple, size: tuple[int, int], what: str) -> np.ndarray:
    """A serialised sensor_msgs/Image as an array. Parsed by hand: librealsense writes 4 bytes after
    the pixel data, which rosbags' deserialiser rejects ("message size mismatch")."""
    b = memoryview(raw)
    try:
        n = struct.unpack_from("<I", b, 12)[0]
        o = 16 + n
        h, w, n = struct.unpack_from("<III", b, o)
        enc = bytes(b[o + 12 : o + 12 + n]).decode("latin-1")
        o += 12 + n
        big, step, n = struct.unpack_from("<BII", b, o)
    except struct.error:
        raise CaptureError([f"{what}: Image message cut short ({len(b)} bytes)"]) from None
    data = b[o + 9 : o + 9 + n]
    if (w, h) != size:
        raise CaptureError([f"{what}: image is {w}x{h} but its camera_info says {size[0]}x{size[1]}"])
    if len(data) < n or n < step * h:
        raise CaptureError([f"{what}: {len(data)} bytes of pixel data for {w}x{h} with {step} bytes a row"])
    if stream[0] == "Depth":
        if enc.lower() not in DEPTH_ENCODINGS:
            raise CaptureError(
                [f"{what}: depth encoding {enc!r}: the import reads 16-bit depth (Z16: mono16, 16UC1)"]
            )
        rows = np.frombuffer(data[: step * h], ">u2" if big else "<u2").reshape(h, step // 2)
        return rows[:, :w].astype(np.uint16)
    if enc.lower() not in COLOR_ENCODINGS:
        raise CaptureError([f"{what}: colour encoding {enc!r}: the import reads rgb8, bgr8, rgba8 or bgra8"])
    ch, bgr = COLOR_ENCODINGS[enc.lower()]
    img = np.frombuffer(data[: step * h], np.uint8).reshape(h, step)[:, : w * ch].reshape(h, w, ch)[..., :3]
    return np.ascontiguousarray(img[..., ::-1] if bgr else img)


def _pairs(path: Path, streams: dict, pairs: list, tc: np.ndarray, cameras: dict, c_from_d, units: float):
    """Second pass over the bag: the paired frames in colour-time order, depth registered to colour
    (a small reorder buffer: a pair is complete once both of its messages have been read)."""
    from rosbags.rosbag1 import Reader, ReaderError

    pair_of = {
        "Color": {i: k for k, (i, _) in enumerate(pairs)},
        "Depth": {j: k for k, (_, j) in enumerate(pairs)},
    }
    kind_of = {_topic(s): kind for kind, s in streams.items()}
    count = {"Color": 0, "Depth": 0}
    held: dict[int, dict] = {}
    emit = 0
    try:
        with Reader(path) as bag:
            conns = [c for c in bag.connections if c.topic in kind_of]
            for conn, _, raw in bag.messages(connections=conns):
                kind = kind_of[conn.topic]
                j, count[kind] = count[kind], count[kind] + 1
                k = pair_of[kind].get(j)
                if k is None:
                    continue
                K, size = cameras[kind]
                img = _image(raw, streams[kind], size, f"{path}: {kind}_{streams[kind][2]} frame {j}")
                if kind == "Depth":
                    img = register_depth(img, K, cameras["Color"][0], c_from_d, units, cameras["Color"][1])
                held.setdefault(k, {})[kind] = img
                while len(held.get(emit, ())) == 2:
                    p, i = held.pop(emit), pairs[emit][0]
                    yield (
                        float(tc[i]),
                        p["Color"],
                        p["Depth"],
                        f"Color_{streams['Color'][2]} frame {i} (t = {tc[i]:.6f} s)",
                    )
                    emit += 1
    except ReaderError as e:
        raise CaptureError([f"{path}: truncated or damaged .bag ({_why(e)})"]) from None


def _why(e: Exception) -> str:
    return re.sub(r"\('(.*)',\)", r"\1", str(e))  # rosbags quotes the cause as a tuple


def register_depth(
    depth: np.ndarray, K_d: np.ndarray, K_c: np.ndarray, c_from_d: np.ndarray, units: float, size: tuple
) -> np.ndarray:
    """Depth (uint16, ``units`` m each) of the depth camera as seen by the colour camera (``size``
    = width, height): every depth pixel is back-projected, moved by ``c_from_d`` and projected, the
    nearest surface winning; a depth pixel is splatted as k x k samples of its footprint (k = the
    colour camera's magnification, rounded up) so that a finer colour image gets no holes. The value
    is the point's z in the colour camera (librealsense's align keeps the depth camera's z and
    includes one more pixel at each footprint's right and bottom edge)."""
    w, h = size
    v, u = np.nonzero(depth)
    z = depth[v, u] * units
    P = K_c @ c_from_d[:3]  # colour pixel (homogeneous) of a depth-camera point
    A = P[:, :3] @ np.linalg.inv(K_d)  # ... of z times a depth pixel (homogeneous)
    base = z * (A @ np.stack([u, v, np.ones_like(u)])) + P[:, 3:]
    step_u, step_v = z * A[:, :1], z * A[:, 1:2]  # per pixel of depth-image offset
    k = max(1, int(np.ceil(max(K_c[0, 0] / K_d[0, 0], K_c[1, 1] / K_d[1, 1]) - 1e-9)))
    offsets = (np.arange(k) + 0.5) / k - 0.5
    out = np.full(h * w, np.inf)
    for du in offsets:
        for dv in offsets:
            q = base + du * step_u + dv * step_v if k > 1 else base
            with np.errstate(divide="ignore", invalid="ignore"):
                uc, vc = np.round(q[0] / q[2]), np.round(q[1] / q[2])
            ok = (q[2] > 0) & (uc >= 0) & (uc < w) & (vc >= 0) & (vc < h)
            np.minimum.at(out, vc[ok].astype(np.int64) * w + uc[ok].astype(np.int64), q[2][ok])
    out[np.isinf(out)] = 0
    return np.clip(np.round(out / units), 0, 65535).astype(np.uint16).reshape(h, w)
