"""Grasp attempts for a person to look at: the gripper's shape at each grasp pose in the world,
and the image grasps drawn as rectangles on the grasp view (and on its Q map where recorded).

Works for any recording with ``/grasp/attempt`` (``grasp_data``, ``grasp_eval``, ``clear_table``):
the gripper is drawn from the attempt's pose and executed opening (``open_width_m``, else
``width_m``); a rectangle needs the attempt's image grasp, either ``image_grasp`` {u, v, angle,
width[, jaw]} or the flat ``u``, ``v``, ``angle_rad``, ``width_px`` [, ``jaw_px``] of grasp_data
(pixels, radians), on the view named by ``view.key`` (the ``/grasp/view`` frame_id).
"""

from __future__ import annotations

import numpy as np
import rerun as rr
from matplotlib import colormaps

from mvlab.grasp.representation import rectangle_corners
from mvlab.sim.gripper import GripperGeometry

OUTCOME_RGB = {"success": (40, 200, 60), "failure": (220, 50, 40)}
OTHER_RGB = (150, 150, 150)  # labels that were not executed (grasp_data's not_executed)


def outcome_colour(event: dict) -> tuple[int, int, int]:
    return OUTCOME_RGB.get(event["outcome"], OTHER_RGB)


def outcome_label(event: dict) -> str:
    """``success``, a failure's reason (``failure`` when none was recorded), or the outcome
    with spaces (``not executed``)."""
    if event["outcome"] == "failure":
        return str(event.get("reason") or "failure")
    return str(event["outcome"]).replace("_", " ")


def gripper_boxes(opening_m: float, geometry: GripperGeometry | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Centres and half sizes (3, 3), metres, of the palm and the two fingers in the grasp frame
    (+Z approach, fingers along X), the fingers' inner faces ``opening_m`` apart."""
    g = geometry or GripperGeometry()
    half_open = max(float(opening_m), 0.0) / 2
    finger_z = g.fingertip_z_m - g.finger_depth_m / 2
    finger_half = (g.pad_thickness_m / 2, g.pad_width_m / 2, g.finger_depth_m / 2)
    palm_x = max(g.palm_size_m[0], 2 * (half_open + g.pad_thickness_m))
    palm_half = (palm_x / 2, g.palm_size_m[1] / 2, g.palm_size_m[2] / 2)
    centres = [(0.0, 0.0, g.palm_face_z_m - palm_half[2]),
               (half_open + finger_half[0], 0.0, finger_z),
               (-half_open - finger_half[0], 0.0, finger_z)]
    return np.array(centres), np.array([palm_half, finger_half, finger_half])


def log_gripper(stream: rr.RecordingStream, entity: str, event: dict) -> None:
    """The attempt's gripper at its world pose, coloured by outcome, its reason as label; nothing
    for an attempt without a pose (grasp_eval: the method found no grasp)."""
    pose = event["pose"]
    if pose is None:
        return
    opening = event.get("open_width_m")
    opening = event["width_m"] if opening is None else opening
    stream.log(entity, rr.Transform3D(translation=pose["position"],
                                      quaternion=rr.Quaternion(xyzw=pose["orientation"])))
    centres, half_sizes = gripper_boxes(opening)
    stream.log(entity, rr.Boxes3D(centers=centres, half_sizes=half_sizes,
                                  colors=[outcome_colour(event)] * 3,
                                  labels=[outcome_label(event), "", ""], show_labels=True))


def image_grasp(event: dict) -> tuple[np.ndarray, float | None] | None:
    """(``[u, v, angle, width]``, jaw px or None) of an attempt's image grasp, if recorded."""
    grasp = event.get("image_grasp")
    if grasp is not None:
        row = [grasp["u"], grasp["v"], grasp["angle"], grasp["width"]]
        return np.asarray(row, dtype=float), grasp.get("jaw")
    if all(key in event for key in ("u", "v", "angle_rad", "width_px")):
        row = [event["u"], event["v"], event["angle_rad"], event["width_px"]]
        return np.asarray(row, dtype=float), event.get("jaw_px")
    return None


def view_key(event: dict) -> str | None:
    view = event.get("view") or {}
    return view.get("key")


def rectangles(attempts: list[dict]) -> rr.LineStrips2D | None:
    """Closed rectangles (pixels) of the attempts that recorded an image grasp."""
    strips, colours, labels = [], [], []
    for event in attempts:
        found = image_grasp(event)
        if found is None:
            continue
        corners = rectangle_corners(found[0], found[1])[0]
        strips.append(np.vstack([corners, corners[:1]]))
        colours.append(outcome_colour(event))
        labels.append(f"{event['attempt']}: {outcome_label(event)}")
    if not strips:
        return None
    return rr.LineStrips2D(strips, colors=colours, labels=labels, radii=rr.Radius.ui_points(1.5))


def quality_image(quality: np.ndarray) -> rr.Image:
    """The Q map (values in [0, 1]) as a viridis colour image."""
    q = np.clip(np.nan_to_num(np.asarray(quality, dtype=np.float32)), 0.0, 1.0)
    rgb = (colormaps["viridis"](q)[..., :3] * 255).astype(np.uint8)
    return rr.Image(rgb)
