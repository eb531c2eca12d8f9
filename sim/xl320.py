"""One emulated ROBOTIS Dynamixel XL-320: its control table, its access rules
and its motor, driving a joint backend.

Sources: the XL-320 e-manual (control table, units, shutdown bits) and the
Protocol 2.0 e-manual (error numbers). Where the manuals leave a behaviour open,
the choice made here is the stricter one, so that a careless master fails in
simulation rather than on the robot; each such choice is marked "Choice:".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import dxl_protocol as dxl
from .joint_backend import JointBackend

MODEL_NUMBER = 350


@dataclass(frozen=True)
class ControlItem:
    """One entry of the control table."""

    name: str
    address: int
    size: int
    writable: bool
    eeprom: bool
    initial: int | None  # None: set at power-on from the motor (e.g. goal = present position)
    minimum: int = 0
    maximum: int = 0


# Address, size, access, initial value and range exactly as the e-manual lists them.
CONTROL_TABLE: tuple[ControlItem, ...] = (
    ControlItem("model_number", 0, 2, False, True, MODEL_NUMBER),
    ControlItem("firmware_version", 2, 1, False, True, None),
    ControlItem("id", 3, 1, True, True, 1, 0, 252),
    ControlItem("baud_rate", 4, 1, True, True, 3, 0, 3),
    ControlItem("return_delay_time", 5, 1, True, True, 250, 0, 254),
    ControlItem("cw_angle_limit", 6, 2, True, True, 0, 0, 1023),
    ControlItem("ccw_angle_limit", 8, 2, True, True, 1023, 0, 1023),
    ControlItem("control_mode", 11, 1, True, True, 2, 1, 2),
    ControlItem("temperature_limit", 12, 1, True, True, 65, 0, 150),
    ControlItem("min_voltage_limit", 13, 1, True, True, 60, 50, 250),
    ControlItem("max_voltage_limit", 14, 1, True, True, 90, 50, 250),
    ControlItem("max_torque", 15, 2, True, True, 1023, 0, 1023),
    ControlItem("status_return_level", 17, 1, True, True, 2, 0, 2),
    ControlItem("shutdown", 18, 1, True, True, 3, 0, 7),
    ControlItem("torque_enable", 24, 1, True, False, 0, 0, 1),
    ControlItem("led", 25, 1, True, False, 0, 0, 7),
    ControlItem("d_gain", 27, 1, True, False, 0, 0, 254),
    ControlItem("i_gain", 28, 1, True, False, 0, 0, 254),
    ControlItem("p_gain", 29, 1, True, False, 32, 0, 254),
    ControlItem("goal_position", 30, 2, True, False, None, 0, 1023),
    ControlItem("moving_speed", 32, 2, True, False, 0, 0, 2047),
    ControlItem("torque_limit", 35, 2, True, False, None, 0, 1023),
    ControlItem("present_position", 37, 2, False, False, 0),
    ControlItem("present_speed", 39, 2, False, False, 0),
    ControlItem("present_load", 41, 2, False, False, 0),
    ControlItem("present_voltage", 45, 1, False, False, 0),
    ControlItem("present_temperature", 46, 1, False, False, 0),
    ControlItem("registered", 47, 1, False, False, 0),
    ControlItem("moving", 49, 1, False, False, 0),
    ControlItem("hardware_error_status", 50, 1, False, False, 0),
    ControlItem("punch", 51, 2, True, False, 32, 0, 1023),
)
ITEMS = {item.name: item for item in CONTROL_TABLE}
TABLE_SIZE = 53  # one past Punch's last byte
assert all(item.size in (1, 2) for item in CONTROL_TABLE)  # check_write relies on it
_ITEM_AT = {}
for _item in CONTROL_TABLE:
    for _offset in range(_item.size):
        _ITEM_AT[_item.address + _offset] = _item

BAUD_RATES_BPS = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000}

# Hardware Error Status / Shutdown bits (XL-320 e-manual, Shutdown(18)).
HW_OVERLOAD = 0x01
HW_OVERHEATING = 0x02
HW_INPUT_VOLTAGE = 0x04

SPEED_UNIT_RPM = 0.111  # Moving Speed / Present Speed unit in joint mode
LOAD_UNIT = 0.001  # Present Load / Torque Limit unit: 0.1 % of the maximum torque
DIRECTION_BIT = 0x400  # bit 10 of speed and load: set = clockwise (negative)
RPM_TO_RAD_S = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class Xl320Model:
    """The physical data of the servo and how its ticks map to the joint angle.

    Ticks: joint angle 0 is `center_tick`, and the angle grows with the tick
    count (the Dynamixel counter-clockwise direction is the joint's positive
    direction). The firmware's dxl module must use the same mapping.
    """

    stall_torque_nm: float = 0.39  # at 7.4 V, 1.1 A (e-manual)
    no_load_speed_rpm: float = 114.0  # at 7.4 V (e-manual)
    deg_per_tick: float = 300.0 / 1024.0  # "0.29 deg": 0..1023 span 300 deg
    center_tick: int = 512
    supply_voltage_v: float = 7.4
    temperature_c: float = 32.0
    firmware_version: int = 29
    #: Torque left at standstill with the motor off (gear train friction, 238:1).
    backdrive_friction_nm: float = 0.02
    #: The servo never drops below this fraction of its torque cap, however
    #: fast it turns (keeps the speed derating from switching a servo off).
    min_torque_fraction: float = 0.1

    def ticks_to_rad(self, ticks: float) -> float:
        """Joint angle of a position in ticks."""
        return math.radians((ticks - self.center_tick) * self.deg_per_tick)

    def rad_to_ticks(self, angle_rad: float) -> int:
        """Nearest tick of a joint angle, clipped to the servo's 0..1023 (NaN: the centre)."""
        if math.isnan(angle_rad):
            return self.center_tick
        ticks = round(self.center_tick + math.degrees(angle_rad) / self.deg_per_tick)
        return max(0, min(1023, ticks))

    @property
    def no_load_speed_rad_s(self) -> float:
        return self.no_load_speed_rpm * RPM_TO_RAD_S


@dataclass
class ServoFaults:
    """Faults injected into one servo (change them at any time)."""

    #: Executes instructions but never answers (a broken TX line).
    no_reply: bool = False
    #: Hardware error bits forced on (HW_OVERLOAD, HW_OVERHEATING, ...): they
    #: latch into Hardware Error Status, raise the alert bit and, through
    #: Shutdown(18), cut the torque, exactly like a real detection.
    hardware_error_bits: int = 0
    #: The joint is jammed in the servo: goal writes are stored but ignored.
    stuck: bool = False


@dataclass
class _Registered:
    address: int
    data: bytes


class ControlTableItems:
    """The items of a servo's control table that its motor never changes,
    read straight from the table `_table` (one byte each): they run for every
    packet and every physics step. Shared by Xl320Servo and its C twin's
    proxy (native_bus.NativeServo)."""

    _table: bytearray | memoryview

    @property
    def servo_id(self) -> int:
        return self._table[_ID]

    @property
    def baud_rate_bps(self) -> int:
        return BAUD_RATES_BPS[self._table[_BAUD]]

    @property
    def return_delay_s(self) -> float:
        """Time from the end of an instruction to the start of the status (2 us units)."""
        return self._table[_RETURN_DELAY] * 2e-6

    @property
    def torque_enabled(self) -> bool:
        return self._table[_TORQUE_ENABLE] == 1


class Xl320Servo(ControlTableItems):
    """The servo side of one XL-320: control table, instructions, motor."""

    def __init__(self, servo_id: int, joint: JointBackend, model: Xl320Model = Xl320Model(),
                 faults: ServoFaults | None = None) -> None:
        self.joint = joint
        self.model = model
        self.faults = faults if faults is not None else ServoFaults()
        self._mem = self._table = bytearray(TABLE_SIZE)
        #: Joint state sensed by the last update() whose Present Position,
        #: Speed and Load are not yet written into the table (see _flush_sense).
        self._sensed = None
        self._registered: _Registered | None = None
        self._setpoint_rad = 0.0
        self._constants_of = None  # the model the cached constants below were computed from
        self._load_eeprom_defaults(keep_id=False, keep_baud=False)
        self._set("id", servo_id)
        self.power_on()

    # ------------------------------------------------------------------ table
    @property
    def memory(self) -> bytearray:
        """The control table (53 bytes), up to date; writable in place (tests do)."""
        if self._sensed is not None:
            self._flush_sense()
        return self._mem

    def get(self, name: str) -> int:
        """A control-table value by item name."""
        item = ITEMS[name]
        if self._sensed is not None and _SENSED_START <= item.address < _SENSED_END:
            self._flush_sense()
        return int.from_bytes(self._mem[item.address:item.address + item.size], "little")

    def _set(self, name: str, value: int) -> None:
        item = ITEMS[name]
        self._mem[item.address:item.address + item.size] = int(value).to_bytes(item.size, "little")

    def _load_eeprom_defaults(self, keep_id: bool, keep_baud: bool) -> None:
        for item in CONTROL_TABLE:
            if not item.eeprom or (keep_id and item.name == "id") or (keep_baud and item.name == "baud_rate"):
                continue
            self._set(item.name, item.initial if item.initial is not None else 0)
        self._set("firmware_version", self.model.firmware_version)

    def power_on(self) -> None:
        """Power-up (or reboot): RAM to its initial values, EEPROM kept, errors cleared."""
        self._sensed = None  # overwritten below anyway
        for item in CONTROL_TABLE:
            if not item.eeprom:
                self._set(item.name, item.initial if item.initial is not None else 0)
        self._set("torque_limit", self.get("max_torque"))
        self._registered = None
        self._sense()
        self._set("goal_position", self.get("present_position"))
        self._setpoint_rad = self.joint.state().position_rad
        self.joint.relax()

    # ---------------------------------------------------------- access rules
    def answers(self, instruction: int) -> bool:
        """Whether a unicast `instruction` gets a status packet (Status Return Level)."""
        if self.faults.no_reply:
            return False
        level = self._mem[_STATUS_RETURN_LEVEL]
        if instruction == dxl.INST_PING:
            return True
        if instruction == dxl.INST_READ:
            return level >= 1
        return level >= 2

    def error_byte(self, error_number: int) -> int:
        """The status error byte: the error number plus the alert bit when a
        hardware error is latched."""
        alert = dxl.ERR_ALERT_BIT if self._mem[_HW_ERROR] else 0
        return error_number | alert

    def ping_params(self) -> bytes:
        """Ping status parameters: model number (LSB first) and firmware version."""
        return bytes(self._mem[0:3])

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """Read `length` bytes at `address`: (error number, data).

        Choice: a read may span the gaps between items (they read as 0), as
        masters read Present Position..Present Load in one go; a read past the
        end of the table is an Access Error.
        """
        if length < 1 or address + length > TABLE_SIZE:
            return dxl.ERR_ACCESS, b""
        if self._sensed is not None and address < _SENSED_END and address + length > _SENSED_START:
            self._flush_sense()
        return dxl.ERR_NONE, bytes(self._mem[address:address + length])

    def check_write(self, address: int, data: bytes) -> int:
        """The error number a write would get (ERR_NONE if it is accepted).

        Every byte must belong to a writable item (gaps and read-only items:
        Access Error), items must be written whole (Data Length Error), EEPROM
        only with torque off (Access Error), values within the item's range
        (Data Range Error) and the goal within the angle limits (Data Limit Error).
        """
        n = len(data)
        if not n or address + n > TABLE_SIZE:
            return dxl.ERR_ACCESS
        end = address + n
        m = self._mem
        torque_on = m[_TORQUE_ENABLE] == 1
        goal = cw = ccw = None
        item_at = _ITEM_AT
        i = address
        while i < end:
            item = item_at.get(i)
            if item is None or not item.writable:
                return dxl.ERR_ACCESS
            if i != item.address or i + item.size > end:
                return dxl.ERR_DATA_LENGTH
            if item.eeprom and torque_on:
                return dxl.ERR_ACCESS
            k = i - address
            value = data[k] if item.size == 1 else data[k] | data[k + 1] << 8  # items are 1 or 2 bytes
            if not item.minimum <= value <= item.maximum:
                return dxl.ERR_DATA_RANGE
            if i == _GOAL:
                goal = value
            elif i == _CW_LIMIT:
                cw = value
            elif i == _CCW_LIMIT:
                ccw = value
            i += item.size
        if goal is not None and m[_CONTROL_MODE] == 2:
            if cw is None:
                cw = m[_CW_LIMIT] | m[_CW_LIMIT + 1] << 8
            if ccw is None:
                ccw = m[_CCW_LIMIT] | m[_CCW_LIMIT + 1] << 8
            if not cw <= goal <= ccw:
                return dxl.ERR_DATA_LIMIT
        return dxl.ERR_NONE

    def write(self, address: int, data: bytes) -> int:
        """Write (all or nothing); returns the error number."""
        error = self.check_write(address, data)
        if error != dxl.ERR_NONE:
            return error
        m = self._mem
        was_enabled = m[_TORQUE_ENABLE] == 1
        m[address:address + len(data)] = data
        if not was_enabled and m[_TORQUE_ENABLE] == 1:
            # Torque on holds where the joint is, then moves toward the goal.
            self._setpoint_rad = self.joint.state().position_rad
        return dxl.ERR_NONE

    def reg_write(self, address: int, data: bytes) -> int:
        """Register a write for a later Action (checked now)."""
        error = self.check_write(address, data)
        if error == dxl.ERR_NONE:
            self._registered = _Registered(address, bytes(data))
            self._set("registered", 1)
        return error

    def action(self) -> int:
        """Execute the registered write; Instruction Error if none is registered."""
        if self._registered is None:
            return dxl.ERR_INSTRUCTION
        registered, self._registered = self._registered, None
        self._set("registered", 0)
        return self.write(registered.address, registered.data)

    def factory_reset(self, option: int) -> int:
        """0xFF: everything; 0x01: all but the ID; 0x02: all but ID and baud rate."""
        if option not in (0xFF, 0x01, 0x02):
            return dxl.ERR_DATA_RANGE
        self._load_eeprom_defaults(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
        self.power_on()
        return dxl.ERR_NONE

    # ------------------------------------------------------------------ motor
    def _constants(self) -> tuple:
        """Per-model constants of update(), computed once per model."""
        model = self.model
        if self._constants_of is not model:
            self._constants_of = model
            self._const = (round(model.supply_voltage_v * 10), round(model.temperature_c),
                           model.no_load_speed_rad_s)
        return self._const

    def update(self, dt_s: float) -> None:
        """One control period: sense the joint, check for errors, drive it.

        Same arithmetic as _sense + _check_hardware_errors + _drive in that
        order (the state is read once: nothing moves the joint in between),
        written on the table bytes, with Present Position/Speed/Load left to
        _flush_sense until someone reads them.
        """
        state = self.joint.state()
        self._sensed = state
        m = self._mem
        voltage, temperature, max_speed = self._constants()
        m[_PRESENT_VOLTAGE] = voltage
        m[_PRESENT_TEMPERATURE] = temperature
        # _check_hardware_errors
        detected = self.faults.hardware_error_bits & 0x07
        if not m[_MIN_VOLTAGE] <= voltage <= m[_MAX_VOLTAGE]:
            detected |= HW_INPUT_VOLTAGE
        if temperature > m[_TEMPERATURE_LIMIT]:
            detected |= HW_OVERHEATING
        if detected:
            m[_HW_ERROR] |= detected
            if detected & m[_SHUTDOWN]:
                m[_TORQUE_LIMIT] = m[_TORQUE_LIMIT + 1] = 0
        # _drive
        velocity = state.velocity_rad_s
        torque_limit = m[_TORQUE_LIMIT] | m[_TORQUE_LIMIT + 1] << 8
        if m[_TORQUE_ENABLE] != 1 or torque_limit == 0:
            self.joint.relax()
            self._setpoint_rad = state.position_rad
            m[_MOVING] = 1 if abs(velocity) > 0.2 else 0
            self.joint.advance(dt_s)
            return
        velocity_rad_s = 0.0
        ramping = False
        if self.faults.stuck:
            pass  # the setpoint stays where the joint jammed
        elif m[_CONTROL_MODE] == 1:  # wheel mode: Moving Speed is a signed output
            raw = m[_MOVING_SPEED] | m[_MOVING_SPEED + 1] << 8
            fraction = (raw & 0x3FF) / 1023.0
            velocity_rad_s = fraction * max_speed * (-1.0 if raw & DIRECTION_BIT else 1.0)
            self._setpoint_rad = state.position_rad + velocity_rad_s * dt_s
            ramping = velocity_rad_s != 0.0
        else:
            model = self.model
            goal_rad = math.radians(((m[_GOAL] | m[_GOAL + 1] << 8) - model.center_tick) * model.deg_per_tick)
            raw = (m[_MOVING_SPEED] | m[_MOVING_SPEED + 1] << 8) & 0x3FF
            speed = max_speed if raw == 0 else min(max_speed, raw * SPEED_UNIT_RPM * RPM_TO_RAD_S)
            error = goal_rad - self._setpoint_rad
            step = speed * dt_s
            if abs(error) <= step:
                self._setpoint_rad = goal_rad
            else:
                self._setpoint_rad += math.copysign(step, error)
                velocity_rad_s = math.copysign(speed, error)
                ramping = True
        max_torque = m[_MAX_TORQUE] | m[_MAX_TORQUE + 1] << 8
        cap = min(torque_limit, max_torque) * LOAD_UNIT * self.model.stall_torque_nm
        # A DC motor's torque falls linearly to zero at the no-load speed.
        derate = max(self.model.min_torque_fraction, 1.0 - abs(velocity) / max_speed)
        self.joint.command(self._setpoint_rad, velocity_rad_s, cap * derate)
        m[_MOVING] = 1 if ramping or abs(velocity) > 0.2 else 0
        self.joint.advance(dt_s)

    def _sense(self) -> None:
        """Sense the joint now (power-on)."""
        self._sensed = self.joint.state()
        self._flush_sense()
        self._set("present_voltage", round(self.model.supply_voltage_v * 10))
        self._set("present_temperature", round(self.model.temperature_c))

    def _flush_sense(self) -> None:
        """Write the last sensed state as Present Position, Speed and Load."""
        state, self._sensed = self._sensed, None
        model = self.model
        m = self._mem
        position = model.rad_to_ticks(state.position_rad)
        m[_PRESENT_POSITION] = position & 0xFF
        m[_PRESENT_POSITION + 1] = position >> 8
        velocity = state.velocity_rad_s
        speed = min(1023, round(abs(velocity) / RPM_TO_RAD_S / SPEED_UNIT_RPM))
        speed |= DIRECTION_BIT if velocity < 0 and speed else 0
        m[_PRESENT_SPEED] = speed & 0xFF
        m[_PRESENT_SPEED + 1] = speed >> 8
        effort = state.effort_nm
        load = min(1023, round(abs(effort) / model.stall_torque_nm / LOAD_UNIT))
        load |= DIRECTION_BIT if effort < 0 and load else 0
        m[_PRESENT_LOAD] = load & 0xFF
        m[_PRESENT_LOAD + 1] = load >> 8


_ID = ITEMS["id"].address
_BAUD = ITEMS["baud_rate"].address
_RETURN_DELAY = ITEMS["return_delay_time"].address
_TEMPERATURE_LIMIT = ITEMS["temperature_limit"].address
_MIN_VOLTAGE = ITEMS["min_voltage_limit"].address
_MAX_VOLTAGE = ITEMS["max_voltage_limit"].address
_MAX_TORQUE = ITEMS["max_torque"].address
_CW_LIMIT = ITEMS["cw_angle_limit"].address
_CCW_LIMIT = ITEMS["ccw_angle_limit"].address
_STATUS_RETURN_LEVEL = ITEMS["status_return_level"].address
_SHUTDOWN = ITEMS["shutdown"].address
_TORQUE_ENABLE = ITEMS["torque_enable"].address
_CONTROL_MODE = ITEMS["control_mode"].address
_GOAL = ITEMS["goal_position"].address
_MOVING_SPEED = ITEMS["moving_speed"].address
_TORQUE_LIMIT = ITEMS["torque_limit"].address
_PRESENT_POSITION = ITEMS["present_position"].address
_PRESENT_SPEED = ITEMS["present_speed"].address
_PRESENT_LOAD = ITEMS["present_load"].address
_PRESENT_VOLTAGE = ITEMS["present_voltage"].address
_PRESENT_TEMPERATURE = ITEMS["present_temperature"].address
_MOVING = ITEMS["moving"].address
_HW_ERROR = ITEMS["hardware_error_status"].address
#: The bytes _flush_sense writes.
_SENSED_START, _SENSED_END = _PRESENT_POSITION, _PRESENT_LOAD + 2
