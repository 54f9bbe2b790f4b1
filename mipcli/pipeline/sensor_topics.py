"""Sensor topics under other names (``mip detect``, ``mip gaze``; docs/perception.md).

Robot logs rarely use this toolkit's default names (``/scan``, ``/lidar/points``,
``/camera/image``, ...). When a role's default topic is absent and the log has exactly one topic
of the role's type, that topic is read and a note says so; when it has several, the choice is
the user's (``--topic ROLE=TOPIC``), never a guess. A name the user gave is used as given.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

from mipcli.errors import DataError
from mipcli.log.codecs.perception import CAMERA_INFO_MSGTYPE, COMPRESSED_MSGTYPE, IMAGE_MSGTYPE

# A camera's message kinds in the order a stage prefers them: raw images, compressed, boxes.
CAMERA_TYPES = ((IMAGE_MSGTYPE, "Image"), (COMPRESSED_MSGTYPE, "CompressedImage"),
                ("mip_msgs/msg/ImageDetections", "ImageDetections"))


def auto_topic(
    reader: Any,
    *,
    role: str,
    name: str,
    default: str,
    msgtypes: Iterable[str],
    kind: str,
    note: Callable[[str], None],
    hint: str = "",
    prefer: Callable[[str], bool] | None = None,
) -> str | None:
    """The topic to read for ``role``, or None when the log has none for it.

    ``name`` when the log has messages on it. Otherwise, only when ``name`` is the role's
    ``default`` (the user did not choose it): the log's one topic of a type in ``msgtypes``
    holding messages, with one ``note`` naming it; among several, the single one ``prefer``
    accepts (a CameraInfo in its image's namespace), also with a note; else a
    :class:`~mipcli.errors.DataError` naming them with the ``--topic`` hint (plus ``hint``).
    ``kind`` names the type in messages (``LaserScan``).
    """
    info = reader.topics.get(name)
    if info is not None and info.count > 0:
        return name
    if name != default:
        return None
    wanted = set(msgtypes)
    found = sorted(t for t, i in reader.topics.items() if i.msgtype in wanted and i.count > 0)
    if not found:
        return None
    if len(found) == 1:
        note(f"no {default}; reading {found[0]}, the log's only {kind} topic (--topic {role}=TOPIC for another)")
        return found[0]
    preferred = [t for t in found if prefer is not None and prefer(t)]
    if len(preferred) == 1:
        note(f"no {default}; reading {preferred[0]}, the {kind} topic beside the camera's "
             f"(--topic {role}=TOPIC for another)")
        return preferred[0]
    raise DataError(f"no {default}, and the log has {len(found)} {kind} topics ({', '.join(found)}): choose with "
                    f"--topic {role}={found[0]}{hint}")


def beside(topic: str) -> Callable[[str], bool]:
    """Whether a topic lives in ``topic``'s namespace or above it (``/cam/camera_info`` is beside
    ``/cam/image_raw`` and ``/cam/image_raw/compressed``): ROS's convention for CameraInfo."""

    def test(other: str) -> bool:
        parent = other.rsplit("/", 1)[0]
        return topic.startswith(parent + "/")

    return test


def auto_camera(
    reader: Any, names: dict[str, str], defaults: dict[str, str], *, roles: tuple[str, str, str],
    note: Callable[[str], None],
) -> dict[str, str]:
    """The camera topics to read, role -> topic, for a stage whose ``roles`` name raw images,
    compressed images and boxes (:data:`CAMERA_TYPES`), plus ``camera_info``.

    When the log has none of the three topics ``names`` gives and none was renamed from
    ``defaults``, the first kind the log has one topic of is chosen (:func:`auto_topic`); the
    CameraInfo is its default topic, else the log's one CameraInfo, else the one beside the
    camera's topic. Empty when the log has no camera.
    """
    chosen = {r: names[r] for r in roles if (i := reader.topics.get(names[r])) is not None and i.count > 0}
    if not chosen and all(names[r] == defaults[r] for r in roles):
        for role, (msgtype, kind) in zip(roles, CAMERA_TYPES):
            topic = auto_topic(reader, role=role, name=names[role], default=defaults[role], msgtypes=[msgtype],
                               kind=kind, note=note)
            if topic is not None:
                chosen[role] = topic
                break
    if chosen:
        camera = next(chosen[r] for r in roles if r in chosen)
        info = auto_topic(reader, role="camera_info", name=names["camera_info"], default=defaults["camera_info"],
                          msgtypes=[CAMERA_INFO_MSGTYPE], kind="CameraInfo", note=note, prefer=beside(camera))
        if info is not None:
            chosen["camera_info"] = info
    return chosen
