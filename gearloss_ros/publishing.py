"""Publishing helpers: what the processes that publish recorded or bridged inputs
(``gearloss-replay``, ``gearloss-can``) share, and the live node's serializer of its losses
(:class:`LossSerializer`)."""

from __future__ import annotations

import math

#: How long a publisher that reached the end of its input waits for reliable subscribers to
#: acknowledge the last messages before the process exits (s). Without the wait, the tail of a
#: short bag or CAN log is lost for subscribers that are still catching up.
ACK_TIMEOUT_S = 2.0


def wait_for_acks(publishers, timeout_s: float = ACK_TIMEOUT_S) -> None:
    """Let reliable subscribers receive what was published (best effort: never raises)."""
    from rclpy.duration import Duration

    for pub in publishers:
        try:
            pub.wait_for_all_acked(Duration(seconds=timeout_s))
        except Exception:  # noqa: BLE001  a publisher without reliable readers: nothing to wait for
            pass


class LossSerializer:
    """``GearTrainLoss`` messages of computed samples as CDR bytes, many at once.

    The live node publishes its batches as serialized messages (rclpy's ``publish`` takes
    ``bytes``): the samples of a batch that share one byte layout (status, evaluator, open shift
    elements, frame) are written with one :func:`gearloss_ros.cdr_columns.serialize` call — the
    analyzer's serializer, from the same field mapping
    (:func:`gearloss_ros.loss_message.sample_columns`) — instead of one Python message filled
    and converted per sample (~0.3 ms each). Built by :meth:`create` only if rclpy decodes its bytes
    as the message filled from the same fields, for the installed ``gearloss_msgs`` (checked on
    a probe message); otherwise the node fills messages
    (:func:`gearloss_ros.loss_message.assign`).
    """

    #: templates kept (:class:`~gearloss_ros.cdr_columns.Template`, one per layout key)
    MAX_TEMPLATES = 256

    def __init__(self, typestore, msgtype: str):
        self._typestore, self._msgtype = typestore, msgtype
        self._templates: dict = {}

    @classmethod
    def create(cls, msg_class, factory) -> tuple[LossSerializer | None, str]:
        """(serializer, '') if the ``bags`` extra (rosbags) is installed and rclpy decodes its
        bytes as ``msg_class`` filled from the same fields (``factory``: the message classes by name, as
        :func:`gearloss_ros.loss_message.fill` takes them); else (None, why not)."""
        from rclpy.serialization import deserialize_message

        from . import loss_message

        try:
            from . import bagio

            ser = cls(bagio.typestore(), bagio.LOSS_TYPE)
            probe = _distinct(loss_message.invalid_fields(
                3, "probe", loss_message.STATUS_ERROR, loss_model="m", stage_names=("A", "BB")))
            probe.update(open_elements=["C"], open_element_slip=[-1.5],
                         open_element_drag=[-2.5], open_element_loss=[-3.5])
            header = {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "f"}
            column = dict(probe, header=header)
            mine = ser.serialize(column, 1)[0]
            # the template path too: laid out from another message of the same layout
            other = dict(_distinct(probe, [100]), header=header)
            ser.serialize(other, 1, key="probe")
            templated = ser.serialize(column, 1, key="probe")[0]
            ser._templates.clear()
            msg = loss_message.fill(factory, probe)
            msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
            msg.header.frame_id = "f"
            # field by field (every number distinct): the padding bytes rmw leaves are arbitrary
            same = (deserialize_message(mine, msg_class) == msg
                    and deserialize_message(templated, msg_class) == msg)
        except Exception as exc:  # noqa: BLE001  any failure: the message path answers
            return None, f"{type(exc).__name__}: {exc}"
        if not same:
            return None, (f"the serialized {msg_class.__name__} is not rclpy's (installed "
                          "gearloss_msgs built from other definitions than msg_defs)")
        return ser, ""

    def serialize(self, columns: dict, m: int, key=None) -> list[bytes]:
        """The CDR bytes of m messages from a column message (see
        :mod:`gearloss_ros.cdr_columns`), one ``bytes`` per message. ``key``: a hashable
        that identifies the group's strings and sequence lengths (e.g. layout, status,
        evaluator, open elements, frame); the group's byte layout is then laid out once per key
        (:class:`~gearloss_ros.cdr_columns.Template`) and reused."""
        from .cdr_columns import Template, serialize

        if key is None:
            buf = serialize(self._typestore, self._msgtype, columns, m)
        else:
            template = self._templates.get(key)
            if template is None:
                if len(self._templates) >= self.MAX_TEMPLATES:
                    self._templates.clear()
                template = self._templates[key] = Template(self._typestore, self._msgtype,
                                                           columns)
            buf = template.write(columns, m)
        blob, size = buf.tobytes(), buf.shape[1]
        return [blob[r * size:(r + 1) * size] for r in range(m)]


def _distinct(fields, counter=None):
    """``fields`` with every NaN replaced by a distinct number (a probe whose fields cannot be
    confused with each other)."""
    counter = counter if counter is not None else [0]
    if isinstance(fields, dict):
        return {k: _distinct(v, counter) for k, v in fields.items()}
    if isinstance(fields, list):
        return [_distinct(v, counter) for v in fields]
    if isinstance(fields, float) and math.isnan(fields):
        counter[0] += 1
        return counter[0] + 0.25
    return fields
