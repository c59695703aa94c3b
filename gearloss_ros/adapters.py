"""Input adapters: the message types the node and the analyzer accept per input, decoded into the
internal sample values. One dispatch by topic *role*, never by topic name.

Roles and accepted types
------------------------
.. list-table::
   :header-rows: 1

   * - role
     - accepted types
     - decoded into
   * - ``input_shaft``
     - ``sensor_msgs/msg/JointState``
     - :class:`ShaftSample`: speed ``velocity[i]`` rad/s, torque ``effort[i]`` N·m of the joint
       named ``joint_name``
   * - ``input_speed``
     - ``std_msgs/msg/Float64``
     - :class:`ScalarSample`, rad/s
   * - ``input_torque``
     - ``std_msgs/msg/Float64``
     - :class:`ScalarSample`, N·m
   * - ``gear``
     - ``gearloss_msgs/msg/GearState``, ``std_msgs/msg/Int8``, ``std_msgs/msg/UInt8``
     - :class:`GearSample`
   * - ``oil_temperature``
     - ``sensor_msgs/msg/Temperature``, ``std_msgs/msg/Float64``
     - :class:`OilSample`, degC

Conventions of the plain types (they carry no header, no joint name, no shift flag):

* ``std_msgs/Float64`` and ``Int8``/``UInt8`` have no stamp: the sample's stamp is the time it was
  received (node clock, or the bag's receive time offline), passed in as ``receive_ns``.
* ``Int8`` gear: the ``GearState.gear`` convention (negative = reverse, 0 = neutral/park,
  1..N = forward). ``UInt8`` gear: 0 = neutral/park, 1..N = forward; it cannot say reverse.
  Neither says ``shift_in_progress``, which is then false: losses are computed during shifts
  with the new gear. Use ``GearState`` where the controller reports shifts.
* ``Float64`` oil temperature is degC, as ``sensor_msgs/Temperature``.
* Speed and torque on two ``Float64`` topics: a sample is made per ``input_speed`` message with
  the latest ``input_torque`` (the pairing is the caller's; see :func:`pair_speed_torque`).

Messages are read by attribute, so rclpy messages (the node) and rosbags messages (the analyzer)
decode alike. A message of another type than the role accepts is a :class:`AdapterError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from gearloss_core.gearbox.validity import joint_missing, joint_without_data

#: type names as ROS 2 writes them (``pkg/msg/Name``)
JOINT_STATE = "sensor_msgs/msg/JointState"
TEMPERATURE = "sensor_msgs/msg/Temperature"
FLOAT64 = "std_msgs/msg/Float64"
INT8 = "std_msgs/msg/Int8"
UINT8 = "std_msgs/msg/UInt8"
GEAR_STATE = "gearloss_msgs/msg/GearState"

ROLES = ("input_shaft", "input_speed", "input_torque", "gear", "oil_temperature")

#: default topic (relative name) and type per role: the node's and the bags' inputs
DEFAULT_TOPICS = {"input_shaft": "input_shaft", "input_speed": "input_speed",
                  "input_torque": "input_torque", "gear": "gear",
                  "oil_temperature": "oil_temperature"}
DEFAULT_TYPES = {"input_shaft": JOINT_STATE, "input_speed": FLOAT64, "input_torque": FLOAT64,
                 "gear": GEAR_STATE, "oil_temperature": TEMPERATURE}


class AdapterError(ValueError):
    """A type a role does not accept, or a message that cannot be decoded (one line)."""


@dataclass(frozen=True)
class ShaftSample:
    """Input shaft speed and torque at one instant.

    ``error`` is non-empty (and speed/torque NaN) when the message did not contain them."""

    stamp_ns: int
    speed: float   #: rad/s
    torque: float  #: N·m
    error: str = ""


@dataclass(frozen=True)
class ScalarSample:
    """One value of a single-quantity input (speed rad/s or torque N·m)."""

    stamp_ns: int
    value: float


@dataclass(frozen=True)
class GearSample:
    stamp_ns: int
    gear: int                 #: negative = reverse, 0 = neutral/park, 1..N forward
    shift_in_progress: bool


@dataclass(frozen=True)
class OilSample:
    stamp_ns: int
    temperature_c: float      #: degC


def normalize_type(name: str) -> str:
    """``pkg/Name`` or ``pkg/msg/Name`` -> ``pkg/msg/Name``."""
    parts = [p for p in str(name).strip().split("/") if p]
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg":
        raise AdapterError(f"not a message type name: {name!r} (expected pkg/msg/Name)")
    return "/".join(parts)


def header_stamp_ns(msg) -> int:
    """A message header's stamp in integer ns."""
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


# ------------------------------------------------------------------------------ decoders
def _joint_state(msg, receive_ns: int, joint_name: str) -> ShaftSample:
    stamp = header_stamp_ns(msg)
    names = list(msg.name)
    if joint_name not in names:
        return ShaftSample(stamp, math.nan, math.nan, joint_missing(joint_name))
    i = names.index(joint_name)
    if i >= len(msg.velocity) or i >= len(msg.effort):
        return ShaftSample(stamp, math.nan, math.nan, joint_without_data(joint_name))
    return ShaftSample(stamp, float(msg.velocity[i]), float(msg.effort[i]))


def _float64(msg, receive_ns: int, joint_name: str) -> ScalarSample:
    return ScalarSample(int(receive_ns), float(msg.data))


def _gear_state(msg, receive_ns: int, joint_name: str) -> GearSample:
    return GearSample(header_stamp_ns(msg), int(msg.gear), bool(msg.shift_in_progress))


def _gear_int(msg, receive_ns: int, joint_name: str) -> GearSample:
    return GearSample(int(receive_ns), int(msg.data), False)


def _temperature(msg, receive_ns: int, joint_name: str) -> OilSample:
    return OilSample(header_stamp_ns(msg), float(msg.temperature))


def _oil_float64(msg, receive_ns: int, joint_name: str) -> OilSample:
    return OilSample(int(receive_ns), float(msg.data))


Decoder = Callable[[Any, int, str], Any]

#: role -> accepted type -> decoder
ADAPTERS: dict[str, dict[str, Decoder]] = {
    "input_shaft": {JOINT_STATE: _joint_state},
    "input_speed": {FLOAT64: _float64},
    "input_torque": {FLOAT64: _float64},
    "gear": {GEAR_STATE: _gear_state, INT8: _gear_int, UINT8: _gear_int},
    "oil_temperature": {TEMPERATURE: _temperature, FLOAT64: _oil_float64},
}


def accepted_types(role: str) -> tuple[str, ...]:
    """The message types a role accepts."""
    return tuple(_role(role))


def _role(role: str) -> dict[str, Decoder]:
    try:
        return ADAPTERS[role]
    except KeyError:
        raise AdapterError(f"unknown input role {role!r} (roles: {', '.join(ROLES)})") from None


def check(role: str, msgtype: str) -> str:
    """The normalized type name if ``role`` accepts ``msgtype``; else AdapterError naming the
    accepted types."""
    name = normalize_type(msgtype)
    if name not in _role(role):
        raise AdapterError(f"{role}: type {name} is not accepted (accepted: "
                           f"{', '.join(accepted_types(role))})")
    return name


def decoder(role: str, msgtype: str) -> Decoder:
    """The decoder of ``msgtype`` for ``role`` (checked once, then called per message)."""
    return _role(role)[check(role, msgtype)]


def decode(role: str, msgtype: str, msg, *, receive_ns: int = 0,
           joint_name: str = "input_shaft"):
    """Decode one message of ``role``: the sample value (see the table of the module)."""
    return decoder(role, msgtype)(msg, receive_ns, joint_name)


def shaft_roles(shaft_type: str) -> tuple[str, ...]:
    """The roles that carry the shaft samples: ``('input_shaft',)`` for a JointState, or
    ``('input_speed', 'input_torque')`` when speed and torque come as two ``Float64`` topics
    (``shaft_type`` = ``std_msgs/msg/Float64``)."""
    name = normalize_type(shaft_type)
    if name == JOINT_STATE:
        return ("input_shaft",)
    if name == FLOAT64:
        return ("input_speed", "input_torque")
    raise AdapterError(f"input shaft type {name} is not accepted (accepted: {JOINT_STATE}, "
                       f"{FLOAT64} as two topics input_speed and input_torque)")


def pair_speed_torque(speed: ScalarSample, torque: ScalarSample | None,
                      timeout_s: float) -> ShaftSample:
    """A shaft sample from a speed message and the latest torque message: stamped with the
    speed's stamp; an error if there is no torque yet or it is older than ``timeout_s``."""
    if torque is None:
        return ShaftSample(speed.stamp_ns, speed.value, math.nan, "no input_torque received")
    age = (speed.stamp_ns - torque.stamp_ns) * 1e-9
    if age > timeout_s:
        return ShaftSample(speed.stamp_ns, speed.value, math.nan,
                           f"stale input_torque (age {age:.3g} s > {timeout_s:g} s)")
    return ShaftSample(speed.stamp_ns, speed.value, torque.value)

