"""The G1's DDS messages (Unitree's ``unitree_hg`` and ``unitree_api`` IDL) and the simulator server's own topics.

Field lists follow Unitree's IDL (``unitree_sdk2py/idl/unitree_hg/msg/dds_``, ``unitree_ros2 .../unitree_hg/msg``).
Octets are declared ``types.byte``: cyclonedds-python 11 maps ``types.uint8`` to XTypes TK_UINT8, which the robot's
Cyclone 0.10 does not know, so such a reader and the robot's writer never match. With ``types.byte`` the type
identifiers equal those of Unitree's C++ SDK (tested against its ``type_info_blob()`` hashes).

The messages that flow at 100–500 Hz serialise through a compiled ``struct`` layout (``hero.deploy.cdr``) instead
of cyclonedds' per-field Python machine: byte-identical (tested), ten to twenty times faster. The same layout gives
the C in-memory image the CRC of LowCmd_ and LowState_ is computed over.
"""

# cyclonedds resolves field annotations itself: no postponed (string) annotations in this module

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from hero.deploy.cdr import compiled, crc_guarded

NUM_MOTOR_SLOTS = 35  # LowCmd_/LowState_ carry 35 motors; the G1 uses 0..28 (29 is arm_sdk's weight)
NUM_HAND_MOTORS = 7  # Dex-3: thumb_0, thumb_1, thumb_2, index_0, index_1, middle_0, middle_1
NUM_PRESS_SENSORS = 7  # the SDK's default HandState_ (unitree_sdk2py idl/default.py); the C++ example uses 9
REMOTE_BYTES = 40

# ---------------------------------------------------------------------------------------------- unitree_hg


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
    mode: types.byte = 0  # 1 = enable, 0 = disable (body); Dex-3: id bits 0-3, status bits 4-6, timeout bit 7
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    tau: types.float32 = 0.0
    kp: types.float32 = 0.0
    kd: types.float32 = 0.0
    reserve: types.uint32 = 0


@crc_guarded
@compiled()
@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowCmd_(IdlStruct, typename="unitree_hg.msg.dds_.LowCmd_"):
    mode_pr: types.byte = 0  # 0 = PR (pitch/roll serial ankle and waist control), 1 = AB (parallel motors)
    mode_machine: types.byte = 0  # the robot type, echoed from LowState_
    motor_cmd: types.array[MotorCmd_, NUM_MOTOR_SLOTS] = field(
        default_factory=lambda: [MotorCmd_() for _ in range(NUM_MOTOR_SLOTS)]
    )
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0, 0, 0, 0])
    crc: types.uint32 = 0


@compiled()
@dataclass
@annotate.final
@annotate.autoid("sequential")
class IMUState_(IdlStruct, typename="unitree_hg.msg.dds_.IMUState_"):
    quaternion: types.array[types.float32, 4] = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])  # w, x, y, z
    gyroscope: types.array[types.float32, 3] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    accelerometer: types.array[types.float32, 3] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy: types.array[types.float32, 3] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    temperature: types.int16 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorState_(IdlStruct, typename="unitree_hg.msg.dds_.MotorState_"):
    mode: types.byte = 0
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    ddq: types.float32 = 0.0
    tau_est: types.float32 = 0.0
    temperature: types.array[types.int16, 2] = field(default_factory=lambda: [0, 0])
    vol: types.float32 = 0.0
    sensor: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])
    motorstate: types.uint32 = 0
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0, 0, 0, 0])


@crc_guarded
@compiled()
@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowState_(IdlStruct, typename="unitree_hg.msg.dds_.LowState_"):
    version: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])
    mode_pr: types.byte = 0
    mode_machine: types.byte = 0
    tick: types.uint32 = 0  # ms counter
    imu_state: IMUState_ = field(default_factory=IMUState_)
    motor_state: types.array[MotorState_, NUM_MOTOR_SLOTS] = field(
        default_factory=lambda: [MotorState_() for _ in range(NUM_MOTOR_SLOTS)]
    )
    wireless_remote: types.array[types.byte, REMOTE_BYTES] = bytes(REMOTE_BYTES)
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0, 0, 0, 0])
    crc: types.uint32 = 0


@compiled(default_shape=(NUM_HAND_MOTORS,))
@dataclass
@annotate.final
@annotate.autoid("sequential")
class HandCmd_(IdlStruct, typename="unitree_hg.msg.dds_.HandCmd_"):
    motor_cmd: types.sequence[MotorCmd_] = field(default_factory=lambda: [MotorCmd_() for _ in range(NUM_HAND_MOTORS)])
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0, 0, 0, 0])


@dataclass
@annotate.final
@annotate.autoid("sequential")
class PressSensorState_(IdlStruct, typename="unitree_hg.msg.dds_.PressSensorState_"):
    pressure: types.array[types.float32, 12] = field(default_factory=lambda: [0.0] * 12)
    temperature: types.array[types.float32, 12] = field(default_factory=lambda: [0.0] * 12)
    lost: types.uint32 = 0
    reserve: types.uint32 = 0


@compiled(default_shape=(NUM_HAND_MOTORS, NUM_PRESS_SENSORS))
@dataclass
@annotate.final
@annotate.autoid("sequential")
class HandState_(IdlStruct, typename="unitree_hg.msg.dds_.HandState_"):
    motor_state: types.sequence[MotorState_] = field(
        default_factory=lambda: [MotorState_() for _ in range(NUM_HAND_MOTORS)]
    )
    press_sensor_state: types.sequence[PressSensorState_] = field(
        default_factory=lambda: [PressSensorState_() for _ in range(NUM_PRESS_SENSORS)]
    )
    imu_state: IMUState_ = field(default_factory=IMUState_)
    power_v: types.float32 = 0.0
    power_a: types.float32 = 0.0
    system_v: types.float32 = 0.0
    device_v: types.float32 = 0.0
    error: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])
    reserve: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])


# ---------------------------------------------------------------------------------------------- unitree_api (RPC)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestIdentity_(IdlStruct, typename="unitree_api.msg.dds_.RequestIdentity_"):
    id: types.int64 = 0
    api_id: types.int64 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestLease_(IdlStruct, typename="unitree_api.msg.dds_.RequestLease_"):
    id: types.int64 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestPolicy_(IdlStruct, typename="unitree_api.msg.dds_.RequestPolicy_"):
    priority: types.int32 = 0
    noreply: bool = False


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestHeader_(IdlStruct, typename="unitree_api.msg.dds_.RequestHeader_"):
    identity: RequestIdentity_ = field(default_factory=RequestIdentity_)
    lease: RequestLease_ = field(default_factory=RequestLease_)
    policy: RequestPolicy_ = field(default_factory=RequestPolicy_)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Request_(IdlStruct, typename="unitree_api.msg.dds_.Request_"):
    header: RequestHeader_ = field(default_factory=RequestHeader_)
    parameter: str = ""  # JSON
    binary: types.sequence[types.byte] = field(default_factory=list)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseStatus_(IdlStruct, typename="unitree_api.msg.dds_.ResponseStatus_"):
    code: types.int32 = 0  # 0 ok, 3102 client send error, 3104 timeout, 3203 API not implemented


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseHeader_(IdlStruct, typename="unitree_api.msg.dds_.ResponseHeader_"):
    identity: RequestIdentity_ = field(default_factory=RequestIdentity_)
    status: ResponseStatus_ = field(default_factory=ResponseStatus_)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Response_(IdlStruct, typename="unitree_api.msg.dds_.Response_"):
    header: ResponseHeader_ = field(default_factory=ResponseHeader_)
    data: str = ""  # JSON
    binary: types.sequence[types.byte] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------- the simulator server's own


@compiled(default_shape=(640 * 480 * 3, 640 * 480 * 4))
@dataclass
@annotate.final
class RGBDImage_(IdlStruct, typename="hero.msg.dds_.RGBDImage_"):
    """One head-camera capture: rgb H×W×3 uint8 and depth H×W float32 metres (0 = no return), both row-major
    little-endian bytes, depth aligned to colour; pinhole intrinsics in pixels; ``stamp`` on the robot's clock."""

    seq: types.uint32 = 0
    stamp: types.float64 = 0.0
    width: types.uint32 = 0
    height: types.uint32 = 0
    fx: types.float64 = 0.0
    fy: types.float64 = 0.0
    cx: types.float64 = 0.0
    cy: types.float64 = 0.0
    rgb: types.sequence[types.byte] = b""  # held as bytes (hero.deploy.cdr)
    depth: types.sequence[types.byte] = b""


@dataclass
@annotate.final
class SimControl_(IdlStruct, typename="hero.msg.dds_.SimControl_"):
    """A request to the simulator server (fault injection, reset); never sent to a robot."""

    seq: types.uint32 = 0
    command: str = ""
    value: types.float64 = 0.0


@dataclass
@annotate.final
class SimEvent_(IdlStruct, typename="hero.msg.dds_.SimEvent_"):
    """Something the simulator server did or saw, with its monotonic clock (same host as its peers)."""

    seq: types.uint32 = 0
    name: str = ""
    monotonic: types.float64 = 0.0
    value: types.float64 = 0.0
