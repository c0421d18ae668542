"""Camera recordings written from a capture, for the import tests: a RealSense .bag in librealsense's
ROS1 layout (written with rosbags), a TUM RGB-D folder and a timestamped color/ + depth/ folder."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hoic.capture import Capture

STREAM_INFO = "uint32 fps\nstring encoding\nbool is_recommended\n"  # realsense_msgs/StreamInfo


def frames_of(cap: Path) -> tuple[list[np.ndarray], list[np.ndarray], Capture]:
    """Colour (RGB) and raw depth (uint16) of every frame of a capture."""
    c = Capture.open(cap)
    depth = [cv2.imread(str(f), cv2.IMREAD_UNCHANGED) for f in c.depth_files]
    return [c.color(i) for i in range(len(c))], depth, c


def write_realsense_bag(
    path: Path,
    colors: list[np.ndarray],
    depths: list[np.ndarray],
    K_color: np.ndarray,
    K_depth: np.ndarray | None = None,
    color_from_depth: np.ndarray | None = None,
    depth_units: float = 0.001,
    times_c: list[float] | None = None,
    times_d: list[float] | None = None,
    streams: tuple[str, ...] = ("Depth", "Color"),
    fps: int = 30,
    first_frame_number: int = 1,
) -> Path:
    """The topics librealsense's recorder writes (file version 3), one Image message per frame at its
    header time, frame numbers from ``first_frame_number`` (open3d's RSBagReader skips number 0)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from scipy.spatial.transform import Rotation

    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(STREAM_INFO, "realsense_msgs/msg/StreamInfo"))
    T = ts.types
    K_depth = K_color if K_depth is None else K_depth
    color_from_depth = np.eye(4) if color_from_depth is None else color_from_depth
    times_c = times_c or [1.0 + i / fps for i in range(len(colors))]
    times_d = times_d or [1.0 + i / fps for i in range(len(depths))]

    def stamp(t: float):
        ns = int(round(t * 1e9))
        return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def transform(M: np.ndarray):
        q = Rotation.from_matrix(M[:3, :3]).as_quat()
        return T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=M[0, 3], y=M[1, 3], z=M[2, 3]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        )

    conns, static = {}, 1  # static information at the first nanosecond, as librealsense writes it

    def put(w, topic, typ, msg, t_ns):
        if topic not in conns:
            conns[topic] = w.add_connection(topic, typ, typestore=ts)
        w.write(conns[topic], t_ns, ts.serialize_ros1(msg, typ))

    kv = lambda k, v: T["diagnostic_msgs/msg/KeyValue"](key=k, value=v)  # noqa: E731
    path.parent.mkdir(parents=True, exist_ok=True)
    sensors = {"Depth": (0, "Stereo Module", "mono16", K_depth, depths[0].shape, np.eye(4)),
               "Color": (1, "RGB Camera", "rgb8", K_color, colors[0].shape, color_from_depth)}  # fmt: skip
    with Writer(path) as w:
        put(w, "/file_version", "std_msgs/msg/UInt32", T["std_msgs/msg/UInt32"](data=3), static)
        for k, v in (("Name", "Intel RealSense D435"), ("Serial Number", "000000000001")):
            put(w, "/device_0/info", "diagnostic_msgs/msg/KeyValue", kv(k, v), static)
        for kind in streams:
            s, name, enc, K, shape, M = sensors[kind]
            base = f"/device_0/sensor_{s}"
            put(w, f"{base}/info", "diagnostic_msgs/msg/KeyValue", kv("Name", name), static)
            info = T["realsense_msgs/msg/StreamInfo"](fps=fps, encoding=enc, is_recommended=True)
            put(w, f"{base}/{kind}_0/info", "realsense_msgs/msg/StreamInfo", info, static)
            ci = T["sensor_msgs/msg/CameraInfo"](
                header=T["std_msgs/msg/Header"](seq=0, stamp=stamp(0), frame_id=""),
                height=shape[0], width=shape[1], distortion_model="Brown Conrady", D=np.zeros(5),
                K=np.asarray(K, float).ravel(), R=np.zeros(9), P=np.zeros(12), binning_x=0, binning_y=0,
                roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                          do_rectify=False),
            )  # fmt: skip
            put(w, f"{base}/{kind}_0/info/camera_info", "sensor_msgs/msg/CameraInfo", ci, static)
            put(w, f"{base}/{kind}_0/tf/0", "geometry_msgs/msg/Transform", transform(M), static)
        if "Depth" in streams:
            units = T["std_msgs/msg/Float32"](data=depth_units)
            put(w, "/device_0/sensor_0/option/Depth Units/value", "std_msgs/msg/Float32", units, static)
        msgs = [("Depth", i, t, d) for i, (t, d) in enumerate(zip(times_d, depths, strict=True))]
        msgs += [("Color", i, t, c) for i, (t, c) in enumerate(zip(times_c, colors, strict=True))]
        for kind, i, t, img in sorted(msgs, key=lambda m: (m[2], m[0])):
            if kind not in streams:
                continue
            s, _, enc, *_ = sensors[kind]
            h, wd = img.shape[:2]
            msg = T["sensor_msgs/msg/Image"](
                header=T["std_msgs/msg/Header"](seq=i + first_frame_number, stamp=stamp(t), frame_id="0"),
                height=h, width=wd, encoding=enc, is_bigendian=0, step=img.strides[0],
                data=np.frombuffer(np.ascontiguousarray(img).tobytes(), np.uint8),
            )  # fmt: skip
            t_ns = int(round(t * 1e9))
            put(w, f"/device_0/sensor_{s}/{kind}_0/image/data", "sensor_msgs/msg/Image", msg, t_ns)
            meta = kv("timestamp_domain", "Hardware Clock")
            put(
                w, f"/device_0/sensor_{s}/{kind}_0/image/metadata", "diagnostic_msgs/msg/KeyValue", meta, t_ns
            )
    return path


def _write(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img)


def write_tum_folder(root: Path, colors, depths, times_c, times_d, scale: float = 5000 / 1000) -> Path:
    """rgb.txt / depth.txt (``timestamp filename``), rgb/ and depth/ pngs, depth value x ``scale``
    (the capture's millimetres -> TUM's 1/5000 m)."""
    lists = {
        "rgb": ["# color images", "# timestamp filename"],
        "depth": ["# depth maps", "# timestamp filename"],
    }
    for kind, times, imgs in (("rgb", times_c, colors), ("depth", times_d, depths)):
        for t, img in zip(times, imgs, strict=True):
            name = f"{kind}/{t:.6f}.png"
            _write(root / name, img if kind == "rgb" else (img.astype(np.float64) * scale).astype(np.uint16))
            lists[kind].append(f"{t:.6f} {name}")
        (root / f"{kind}.txt").write_text("\n".join(lists[kind]) + "\n")
    return root


def write_stamped_folder(root: Path, colors, depths, times_c, times_d, ext: str = "png") -> Path:
    """color/<timestamp>.<ext> and depth/<timestamp>.png."""
    for t, img in zip(times_c, colors, strict=True):
        _write(root / "color" / f"{t:.6f}.{ext}", img)
    for t, img in zip(times_d, depths, strict=True):
        _write(root / "depth" / f"{t:.6f}.png", img)
    return root
