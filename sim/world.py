"""The PyBullet world: a plane, the robot (ciqr or normal, any damage case),
its servo bus and its IMU, stepped in lockstep at a fixed time step.

The servos are emulated in Python (sim/xl320.py, sim/servo_bus.py: the
reference, and the only one with bus noise) or by their bit-identical C twin
(sim/native_bus.py), chosen by WorldSettings.servo_emulator; the physics
sees the same motor commands either way.

The world owns its BulletClient (DIRECT unless `gui` is set) and never touches
pybullet's global state. Joint targets reach the joints only through the servo
bus, as Protocol 2.0 bytes, exactly as the firmware's will.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import math
import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._stdio import c_output_silenced, c_stdout_silenced

try:
    with c_output_silenced((1, 2)):  # the import's build-time banner goes to stderr
        import pybullet
        from pybullet_utils.bullet_client import BulletClient
except ModuleNotFoundError as exc:  # the [sim] extra is optional: say which one is missing
    from ciqr_host.errors import CiqrError as _CiqrError

    raise _CiqrError(f"the simulator needs PyBullet ({exc.name} is not installed): pip install 'ciqr[sim]'") from None

from . import dxl_protocol as dxl
from .damage import JOINTS_PER_LEG, NUM_LEGS, DamageCase, damage_case, servo_id
from .imu import ImuEmulator, ImuSample, ImuSettings
from .joint_backend import JointState, UnloadedJoint
from ciqr_host.errors import CiqrError

from .robot_model import RobotParams, joint_name, link_name, load_robot, write_urdf
from .native_bus import NativeServoBus, native_available, native_unavailable_reason
from .native_imu import MAX_SAMPLES_PER_STEP, NativeImuEmulator, native_imu_available
from .native_world import NativeStepper, native_stepping_unavailable_reason
from .servo_bus import BusSettings, ServoBus
from .xl320 import BAUD_RATES_BPS, ITEMS, Xl320Model, Xl320Servo
from .faults import FaultInjector, FaultPlan

#: The standing pose (hip yaw, hip pitch, knee) in degrees, kin's default
#: stance: thigh horizontal, shank vertical, feet 0.110 m out from the hip-yaw
#: axes and 0.090 m below the hips.
STAND_POSE_DEG = (0.0, 0.0, -90.0)


@dataclass
class WorldSettings:
    """What world to build. Units are in the names."""

    robot: str = "ciqr"  # a name in sim/robots/ or a path to a .toml
    damage: str = "none"  # a key of ciqr_sim.damage.DAMAGE_CASES
    sim_time_step_s: float = 1.0 / 240.0
    solver_iterations: int = 50
    gravity_m_s2: float = 9.81
    ground_friction: float = 1.0  # Bullet multiplies this with each part's friction
    initial_pose_deg: tuple[float, float, float] = STAND_POSE_DEG
    #: Gap between the lowest point of the robot and the ground at the start.
    drop_height_m: float = 0.0005
    #: Bullet's position-motor gains (per step); the servo caps the torque.
    motor_position_gain: float = 0.3
    motor_velocity_gain: float = 1.0
    #: Baud Rate register of every servo (the bus master's own rate is bus.baud_rate_bps).
    servo_baud_rate_bps: int = 1_000_000
    gui: bool = False
    imu: ImuSettings = field(default_factory=ImuSettings)
    bus: BusSettings = field(default_factory=BusSettings)
    #: "python" (sim/xl320.py), "native" (its C twin, sim/native_bus.py: no
    #: bus noise) or "auto": native when it is built and the bus is noiseless.
    servo_emulator: str = "auto"
    #: Faults injected at run time (sim/faults.py): servo faults by ID and time, link noise.
    faults: FaultPlan = field(default_factory=FaultPlan)
    #: "python" (sim/imu.py), "native" (its C twin, sim/native_imu.py: no
    #: magnetometer) or "auto": native when it is built and there is no magnetometer.
    imu_emulator: str = "auto"
    #: "python" (World.step's loop) or "auto": World.step in C
    #: (sim/native_world.py) when the servos and the IMU are native, the
    #: world is DIRECT and PyBullet's C API can be reached; the same bits.
    stepper: str = "auto"


class PyBulletJoints:
    """The world's servo joints as one group: their states come from one
    getJointStates call per physics step (taken at the first state() after a
    step) and their motor commands go to Bullet in one setJointMotorControlArray
    per control mode, just before the step (`flush`). Bullet applies motor
    settings only when it steps and keeps them until they are changed, so
    this is the same physics as one setJointMotorControl2/getJointState per
    joint and per call, in fewer crossings into C."""

    def __init__(self, client: BulletClient, body: int) -> None:
        cid = client._client
        self._get_states = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        self._control = functools.partial(pybullet.setJointMotorControlArray, physicsClientId=cid)
        self._body = body
        self._indices: list[int] = []
        self._states: list[JointState] | None = None
        # Per joint, its latest command: (mode, target position, target velocity, force, kp, kd).
        self._commands: list[tuple | None] = []
        self._dirty = False

    def add(self, joint_index: int) -> int:
        self._indices.append(joint_index)
        self._commands.append(None)
        self._states = None
        return len(self._indices) - 1

    def state(self, slot: int) -> JointState:
        states = self._states
        if states is None:
            states = self._states = [JointState(position, velocity, torque) for position, velocity, _, torque
                                     in self._get_states(self._body, self._indices)]
        return states[slot]

    def command(self, slot: int, command: tuple) -> None:
        self._commands[slot] = command
        self._dirty = True

    def flush(self) -> None:
        """Send the commands given since the last flush; the states go stale."""
        self._states = None
        if not self._dirty:
            return
        self._dirty = False
        position, velocity = [], []
        for index, command in zip(self._indices, self._commands):
            if command is not None:
                (position if command[0] == pybullet.POSITION_CONTROL else velocity).append((index, command))
        for mode, group in ((pybullet.POSITION_CONTROL, position), (pybullet.VELOCITY_CONTROL, velocity)):
            if not group:
                continue
            indices = [index for index, _ in group]
            commands = [command for _, command in group]
            if mode == pybullet.POSITION_CONTROL:
                self._control(self._body, indices, mode, targetPositions=[c[1] for c in commands],
                              targetVelocities=[c[2] for c in commands], forces=[c[3] for c in commands],
                              positionGains=[c[4] for c in commands], velocityGains=[c[5] for c in commands])
            else:
                self._control(self._body, indices, mode, targetVelocities=[c[2] for c in commands],
                              forces=[c[3] for c in commands], velocityGains=[c[5] for c in commands])
        self._commands = [None] * len(self._commands)


class NativePyBulletJoints:
    """The world's servo joints for a NativeServoBus: the same Bullet calls as
    PyBulletJoints, with the servo work in C. After every change to the
    joints (a step, a reset) their states go to the bank at once, so the C
    servos always sense the joints as they are now (PyBulletJoints reads
    them at the first state() after the change: the same values). The
    commands come back from C per step; which joints are in which control
    mode changes rarely, so the index and gain lists are kept per layout."""

    def __init__(self, client: BulletClient, body: int, indices: list[int]) -> None:
        cid = client._client
        self._get_states = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        self._control = functools.partial(pybullet.setJointMotorControlArray, physicsClientId=cid)
        self._body = body
        self._indices = list(indices)
        self._bank = None

    def initial_states(self) -> list[JointState]:
        """The joints' states now, slot order (for the servos' power-on)."""
        if not self._indices:
            return []
        return [JointState(q, v, t) for q, v, _, t in self._get_states(self._body, self._indices)]

    def attach(self, bus: NativeServoBus) -> None:
        """Serve `bus`, whose external joints are these, in this order."""
        from .native_bus import _lib

        lib = _lib()
        n = len(self._indices)
        if bus.external_count() != n:
            raise CiqrError(f"the native bus has {bus.external_count()} external joints, the world {n}")
        self._bank = bus.handle
        self._bank_step, self._take, self._set_states = lib.xlb_step, lib.xlb_take_commands, lib.xlb_set_joint_states
        self._params = []
        out = (ctypes.c_double * 3)()
        for slot in range(n):
            lib.xlb_external_params(self._bank, slot, out)
            self._params.append(tuple(out))  # friction, kp, kd
        self._commands = (ctypes.c_double * max(1, 3 * n))()
        self._commands_address = ctypes.addressof(self._commands)
        self._states = (ctypes.c_double * max(1, 3 * n))()
        self._states_address = ctypes.addressof(self._states)
        self._pack_states = functools.partial(struct.Struct(f"{3 * n}d").pack_into, self._states, 0)
        self._unpack = [struct.Struct(f"{3 * k}d").unpack_from for k in range(n + 1)]
        self._layouts: dict[int, tuple] = {}

    def sense(self) -> None:
        """Hand the joints' present states to the bank."""
        if self._indices:
            q, v, _, t = zip(*self._get_states(self._body, self._indices))
            self._pack_states(*q, *v, *t)
            self._set_states(self._bank, self._states_address, len(self._indices))

    def step_servos(self, dt_s: float) -> None:
        """One control period of every servo, its commands sent to Bullet."""
        layout = self._bank_step(self._bank, dt_s, self._commands_address)
        if layout:
            self._send(layout)

    def flush(self) -> None:
        """Send the commands given since the last flush; sense the joints again."""
        layout = self._take(self._bank, self._commands_address)
        if layout:
            self._send(layout)
        self.sense()

    def _send(self, layout: int) -> None:
        plan = self._layouts.get(layout)
        if plan is None:
            plan = self._layouts[layout] = self._plan(layout)
        position, n, kp, kd, velocity = plan
        if n:
            c = self._unpack[n](self._commands)
            self._control(self._body, position, pybullet.POSITION_CONTROL, targetPositions=c[:n],
                          targetVelocities=c[n:2 * n], forces=c[2 * n:], positionGains=kp, velocityGains=kd)
        if velocity:
            self._control(self._body, velocity[0], pybullet.VELOCITY_CONTROL, targetVelocities=velocity[1],
                          forces=velocity[2], velocityGains=velocity[3])

    def _plan(self, layout: int) -> tuple:
        """For one layout (pending mask << 32 | position mask): the position
        group's indices and gains, and the velocity group's whole call (the
        relax command, (VELOCITY_CONTROL, 0.0, 0.0, friction, 0.0, 1.0), is
        fixed per joint)."""
        pending, position = layout >> 32, layout & 0xFFFFFFFF
        slots = range(len(self._indices))
        pos = [k for k in slots if position >> k & 1]
        vel = [k for k in slots if pending >> k & 1 and not position >> k & 1]
        velocity = None
        if vel:
            velocity = ([self._indices[k] for k in vel], [0.0] * len(vel), [self._params[k][0] for k in vel],
                        [1.0] * len(vel))
        return ([self._indices[k] for k in pos], len(pos), [self._params[k][1] for k in pos],
                [self._params[k][2] for k in pos], velocity)


class PyBulletJoint:
    """A servo's joint in the world: Bullet's position motor with a torque cap
    (one member of the world's PyBulletJoints)."""

    def __init__(self, group: PyBulletJoints, joint_index: int, friction_nm: float,
                 position_gain: float, velocity_gain: float) -> None:
        self._group = group
        self._slot = group.add(joint_index)
        self._relax = (pybullet.VELOCITY_CONTROL, 0.0, 0.0, friction_nm, 0.0, 1.0)
        self._kp = position_gain
        self._kd = velocity_gain

    def command(self, setpoint_rad: float, velocity_rad_s: float, max_torque_nm: float) -> None:
        self._group.command(self._slot, (pybullet.POSITION_CONTROL, setpoint_rad, velocity_rad_s, max_torque_nm,
                                         self._kp, self._kd))

    def relax(self) -> None:
        # Torque off: a velocity motor aiming at zero with only the gear friction.
        self._group.command(self._slot, self._relax)

    def state(self) -> JointState:
        return self._group.state(self._slot)

    def advance(self, dt_s: float) -> None:
        pass  # the world steps the physics


def origin_velocity(com_position_m, origin_m, com_velocity_m_s, angular_velocity_rad_s) -> np.ndarray:
    """The body origin's velocity from its centre of mass's: v + w x r, r
    from the centre of mass to the origin (the IMU's input; imu_emu.c has
    the same operations in C)."""
    rx, ry, rz = origin_m[0] - com_position_m[0], origin_m[1] - com_position_m[1], origin_m[2] - com_position_m[2]
    wx, wy, wz = angular_velocity_rad_s
    v = com_velocity_m_s
    return np.array((v[0] + (wy * rz - wz * ry), v[1] + (wz * rx - wx * rz), v[2] + (wx * ry - wy * rx)))


def _require_display() -> None:
    """Fail with one line when PyBullet's GUI could not reach an X server: it
    prints "cannot connect to X server" and exit(1)s the whole process then,
    with no exception and no clean-up."""
    display = os.environ.get("DISPLAY")
    if not display:
        raise CiqrError("--gui needs a display: DISPLAY is not set (run under xvfb-run for a virtual one)")
    try:
        xlib = ctypes.CDLL("libX11.so.6")  # what PyBullet's GUI loads
    except OSError:
        raise CiqrError("--gui needs the X11 client library libX11.so.6 (Debian: libx11-6)") from None
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(None)
    if not handle:
        raise CiqrError(f"--gui needs a display: cannot connect to the X server at DISPLAY={display} "
                        f"(run under xvfb-run for a virtual one)")
    xlib.XCloseDisplay(handle)


class World:
    """One simulated robot on a plane."""

    _run_tallied = False  # end_run() (an instance attribute once a run starts)

    def __init__(self, settings: WorldSettings | None = None) -> None:
        self.settings = s = settings if settings is not None else WorldSettings()
        baud_codes = {bps: code for code, bps in BAUD_RATES_BPS.items()}
        if s.servo_baud_rate_bps not in baud_codes:
            raise CiqrError(f"the XL-320 cannot run at {s.servo_baud_rate_bps} bps: "
                            f"choose one of {', '.join(map(str, baud_codes))}")
        emulator = _servo_emulator(s)  # before anything is built: a refusal leaves nothing open
        imu_emulator = _imu_emulator(s)
        if s.stepper not in ("python", "auto"):
            raise CiqrError(f"stepper {s.stepper!r}: choose 'python' or 'auto'")
        self.params: RobotParams = load_robot(s.robot)
        self.damage: DamageCase = damage_case(s.damage)
        if s.gui:
            _require_display()
        self._files = tempfile.TemporaryDirectory(prefix="ciqr_sim_")
        with c_stdout_silenced():
            try:
                self.client = BulletClient(connection_mode=pybullet.GUI if s.gui else pybullet.DIRECT)
            except pybullet.error as exc:  # e.g. a second GUI in one process
                self._files.cleanup()
                raise CiqrError(f"cannot connect to PyBullet: {exc}") from None
        c = self.client
        c.setTimeStep(s.sim_time_step_s)
        c.setPhysicsEngineParameter(numSolverIterations=s.solver_iterations, deterministicOverlappingPairs=1)
        c.setGravity(0, 0, -s.gravity_m_s2)
        plane_shape = c.createCollisionShape(pybullet.GEOM_PLANE)
        self.plane = c.createMultiBody(0, plane_shape)
        c.changeDynamics(self.plane, -1, lateralFriction=s.ground_friction)

        urdf = write_urdf(self.params, self.damage, Path(self._files.name))
        self.robot = c.loadURDF(str(urdf), flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        self._index_links_and_joints()
        self._set_friction()
        self.time_s = 0.0
        #: Physics steps taken (World.step), for the studies' bench (TALLY_ENV).
        self.steps_taken = 0
        self._place_at_start(s.initial_pose_deg)

        model = Xl320Model(
            stall_torque_nm=self.params.servo.stall_torque_nm,
            no_load_speed_rpm=self.params.servo.no_load_speed_rpm,
            deg_per_tick=self.params.servo.deg_per_tick,
            center_tick=self.params.servo.center_tick,
            supply_voltage_v=self.params.servo.supply_voltage_v)
        self.servo_model = model
        #: The servo emulator in use: "python" or "native".
        self.servo_emulator = emulator
        #: The IMU emulator in use: "python" or "native" (which draws from self.imu's generator).
        self.imu_emulator = imu_emulator
        self._baud_code = baud_codes[s.servo_baud_rate_bps]
        cid = c._client
        self._step_simulation = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._get_base_pose = functools.partial(pybullet.getBasePositionAndOrientation, physicsClientId=cid)
        self._get_base_velocity = functools.partial(pybullet.getBaseVelocity, physicsClientId=cid)
        self._multiply_transforms = functools.partial(pybullet.multiplyTransforms, physicsClientId=cid)
        #: Base centre-of-mass frame to body frame (fixed by the URDF).
        self._com_to_body = c.invertTransform(*self._inertial_offset())
        #: Bullet's state as built, before any step: reset() goes back to it.
        self._built_state = c.saveState()
        self._start_run()

    def _start_run(self) -> None:
        """What a run adds to the built world: the servos on their bus, the
        fault injector, the IMU, native stepping (fresh for every run)."""
        s = self.settings
        self._run_tallied = False
        if self.servo_emulator == "native":
            self._build_native_bus(self.servo_model, self._baud_code)
        else:
            self._build_python_bus(self.servo_model, self._baud_code)
        #: Applies the plan's servo faults before each physics step (None: no servo fault).
        try:
            self.fault_injector = FaultInjector(self.bus, s.faults) if s.faults.servos else None
        except CiqrError:
            self.close()
            raise
        self.imu = ImuEmulator(s.imu, self.params.imu.position_m, s.gravity_m_s2)
        if self.imu_emulator == "native":
            self._native_imu = NativeImuEmulator(self.imu)
            self._feed_imu = self._feed_native_imu
        self.imu_samples: list[ImuSample] = []
        self._feed_imu()
        #: Steps the world in C (None: in Python); stepping_reason says why not.
        self.native_stepper, self.stepping_reason = self._native_stepper()

    def reset(self, imu: ImuSettings | None = None, faults: FaultPlan | None = None,
              bus: BusSettings | None = None) -> None:
        """Back to the world as built, for another run on the same robot:
        Bullet's state restored (restoreState: poses, velocities, contacts),
        new servos (on a bus with `bus`'s settings, e.g. another noise seed),
        IMU (with `imu`'s settings, e.g. another seed) and fault plan, time 0.
        A run after reset() is the run of a fresh World with those settings,
        bit for bit (tests/python/test_world_reuse.py), for the cost of the
        restore instead of a new physics client and URDF. What was built on
        the old bus (a firmware's bus port) must be built again on the new
        one. Settings that would need another emulator are refused, and
        nothing is changed then."""
        if self.client is None:
            raise CiqrError("reset() of a closed world")
        changes = {k: v for k, v in (("imu", imu), ("faults", faults), ("bus", bus)) if v is not None}
        if changes:
            settings = dataclasses.replace(self.settings, **changes)
            if _imu_emulator(settings) != self.imu_emulator:
                raise CiqrError("reset(): these IMU settings need another IMU emulator: build a new World")
            if _servo_emulator(settings) != self.servo_emulator:
                raise CiqrError("reset(): these bus settings need another servo emulator: build a new World")
            self.settings = settings
        self.end_run()
        self.client.restoreState(self._built_state)
        self.time_s = 0.0
        self.steps_taken = 0
        self._start_run()

    def end_run(self) -> None:
        """The present run is over (for the studies' tally, TALLY_ENV): its
        simulated seconds are counted once, by the first of end_run(),
        reset() and close(). A world kept for the next run ends its run here."""
        if not self._run_tallied:
            self._run_tallied = True
            _tally(self.steps_taken * self.settings.sim_time_step_s)

    # ------------------------------------------------------------- building
    def _native_stepper(self) -> tuple[NativeStepper | None, str | None]:
        s = self.settings
        if s.stepper == "python":
            return None, "stepper='python'"
        if self.servo_emulator != "native" or self.imu_emulator != "native" or s.gui:
            return None, "native stepping needs the native servos and IMU, in DIRECT mode"
        if round(s.imu.rate_hz * s.sim_time_step_s) + 1 > MAX_SAMPLES_PER_STEP:
            return None, "more IMU samples per physics step than native stepping holds"
        reason = native_stepping_unavailable_reason()
        if reason is not None:
            return None, reason
        try:
            return NativeStepper(self, self._native_imu), None
        except CiqrError as exc:
            return None, str(exc)

    def _servo_slots(self):
        """(servo ID, PyBullet joint index or None, joint number) in bus order."""
        for leg in range(NUM_LEGS):
            if not self.damage.has_leg(leg):
                continue
            for j in range(JOINTS_PER_LEG):
                yield servo_id(leg, j), self.joint_index.get((leg, j)), j

    def _build_python_bus(self, model: Xl320Model, baud_code: int) -> None:
        s = self.settings
        servos = []
        self.joints = PyBulletJoints(self.client, self.robot)
        for sid, index, j in self._servo_slots():
            if index is None:  # lost link3: the knee servo turns nothing
                backend = UnloadedJoint(math.radians(s.initial_pose_deg[j]))
            else:
                backend = PyBulletJoint(self.joints, index, model.backdrive_friction_nm,
                                        s.motor_position_gain, s.motor_velocity_gain)
                backend.relax()
            servo = Xl320Servo(sid, backend, model)
            servo.memory[ITEMS["baud_rate"].address] = baud_code
            servos.append(servo)
        self.bus = ServoBus(servos, s.bus)

    def _build_native_bus(self, model: Xl320Model, baud_code: int) -> None:
        s = self.settings
        slots = list(self._servo_slots())
        self.joints = NativePyBulletJoints(self.client, self.robot,
                                           [index for _, index, _ in slots if index is not None])
        states = iter(self.joints.initial_states())
        self.bus = bus = NativeServoBus(s.bus)
        for sid, index, j in slots:
            if index is None:  # lost link3: the knee servo turns nothing
                servo = bus.add_unloaded(sid, model, math.radians(s.initial_pose_deg[j]))
            else:
                servo = bus.add_external(sid, model, model.backdrive_friction_nm, s.motor_position_gain,
                                         s.motor_velocity_gain, next(states))
            servo.memory[ITEMS["baud_rate"].address] = baud_code
        self.joints.attach(bus)

    def _index_links_and_joints(self) -> None:
        c = self.client
        by_joint = {}
        by_link = {}
        for i in range(c.getNumJoints(self.robot)):
            info = c.getJointInfo(self.robot, i)
            by_joint[info[1].decode()] = i
            by_link[info[12].decode()] = i
        #: (leg, joint) -> PyBullet joint index, for the joints that exist.
        self.joint_index = {(leg, j): by_joint[joint_name(leg, j)]
                            for leg in range(NUM_LEGS) for j in range(JOINTS_PER_LEG)
                            if joint_name(leg, j) in by_joint}
        #: (leg, "link1"|"link2"|"link3"|"foot") -> PyBullet link index.
        self.link_index = {(leg, n): by_link[link_name(leg, n)]
                           for leg in range(NUM_LEGS) for n in ("link1", "link2", "link3", "foot")
                           if link_name(leg, n) in by_link}

    def _set_friction(self) -> None:
        c, p = self.client, self.params
        c.changeDynamics(self.robot, -1, lateralFriction=p.body.friction)
        for (leg, name), index in self.link_index.items():
            if name == "foot":
                friction = p.legs.foot_friction
            elif name in ("link2", "link3") and p.prolegs.enabled:
                # One friction per link in Bullet: the proleg is the part that
                # touches the ground there.
                friction = p.prolegs.friction
            else:
                friction = p.legs.link_friction
            c.changeDynamics(self.robot, index, lateralFriction=friction)

    def _place_at_start(self, pose_deg) -> None:
        c = self.client
        for (leg, j), index in self.joint_index.items():
            c.resetJointState(self.robot, index, math.radians(pose_deg[j]), 0.0)
        self.set_body_pose((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0))
        lowest = min(c.getAABB(self.robot, i)[0][2] for i in range(-1, c.getNumJoints(self.robot)))
        self.set_body_pose((0.0, 0.0, 1.0 - lowest + self.settings.drop_height_m), (0.0, 0.0, 0.0, 1.0))

    # ------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance `n` physics steps: servos sense and drive, physics, IMU."""
        dt = self.settings.sim_time_step_s
        if self.fault_injector is not None and n > 1:
            for _ in range(n):
                self.step(1)
            return
        self.steps_taken += n
        if self.fault_injector is not None:
            self.fault_injector(self.time_s)
        elif self.native_stepper is not None:
            self.time_s = self.native_stepper.step(self.time_s, n, dt, self.imu_samples)
            return
        if self.servo_emulator == "native":
            step_servos, step_simulation, sense, feed_imu = self.joints.step_servos, self._step_simulation, \
                self.joints.sense, self._feed_imu
            for _ in range(n):
                step_servos(dt)
                step_simulation()
                sense()  # the joints as they now are, for the next update and any bus traffic before it
                self.time_s += dt
                feed_imu()
            return
        update, flush, step_simulation, feed_imu = self.bus.update, self.joints.flush, self._step_simulation, \
            self._feed_imu
        for _ in range(n):
            update(dt)
            flush()
            step_simulation()
            self.time_s += dt
            feed_imu()

    def _feed_imu(self) -> None:
        # body_pose() and body_velocity() in one pass: the same Bullet calls
        # and the same float operations, made once.
        com_pos, com_orn = self._get_base_pose(self.robot)
        v_com, w = self._get_base_velocity(self.robot)
        origin, orientation = self._multiply_transforms(com_pos, com_orn, *self._com_to_body)
        samples = self.imu.observe(self.time_s, orientation, origin_velocity(com_pos, origin, v_com, w), np.array(w))
        if samples:
            self.imu_samples.extend(samples)

    def _feed_native_imu(self) -> None:
        # _feed_imu's Bullet calls; the velocity and the samples in C (sim/native/imu_emu.c).
        com_pos, com_orn = self._get_base_pose(self.robot)
        v_com, w = self._get_base_velocity(self.robot)
        origin, orientation = self._multiply_transforms(com_pos, com_orn, *self._com_to_body)
        samples = self._native_imu.observe(self.time_s, com_pos, origin, orientation, v_com, w)
        if samples:
            self.imu_samples.extend(samples)

    def take_imu_samples(self) -> list[ImuSample]:
        """IMU samples produced since the last call."""
        samples, self.imu_samples = self.imu_samples, []
        return samples

    # --------------------------------------------------------------- body
    def _inertial_offset(self):
        info = self.client.getDynamicsInfo(self.robot, -1)
        return info[3], info[4]

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Body frame origin (m) and orientation (quaternion x, y, z, w) in the world.

        Bullet reports the base's centre-of-mass frame; the body frame is the
        URDF base frame, one fixed transform away.
        """
        pos, orn = self.body_pose_tuples()
        return np.array(pos), np.array(orn)

    def body_pose_tuples(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """body_pose() as plain tuples, the same floats in a third of the time
        (the bridges take the truth with it 50 times a simulated second)."""
        com_pos, com_orn = self._get_base_pose(self.robot)
        return self._multiply_transforms(com_pos, com_orn, *self._com_to_body)

    def set_body_pose(self, position_m, orientation_xyzw) -> None:
        """Put the body frame at a pose (velocities untouched)."""
        c = self.client
        pos, orn = c.multiplyTransforms(position_m, orientation_xyzw, *self._inertial_offset())
        c.resetBasePositionAndOrientation(self.robot, pos, orn)

    def body_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity of the body frame origin and angular velocity, world axes."""
        c = self.client
        v_com, w = c.getBaseVelocity(self.robot)
        com_pos, _ = c.getBasePositionAndOrientation(self.robot)
        origin, _ = self.body_pose()
        w = np.array(w)
        return np.array(v_com) + np.cross(w, origin - np.array(com_pos)), w

    def body_position_m(self) -> np.ndarray:
        """Body frame origin in the world (m)."""
        return self.body_pose()[0]

    def body_rpy_deg(self) -> np.ndarray:
        """Roll, pitch, yaw of the body (degrees)."""
        _, orn = self.body_pose()
        return np.degrees(self.client.getEulerFromQuaternion(orn))

    def body_yaw_deg(self) -> float:
        """Heading, counter-clockwise seen from above (degrees)."""
        return float(self.body_rpy_deg()[2])

    # --------------------------------------------------------------- legs
    def joint_angles_rad(self) -> np.ndarray:
        """Joint angles in leg-major order (12 values; NaN where a joint is gone)."""
        q = np.full(NUM_LEGS * JOINTS_PER_LEG, np.nan)
        for (leg, j), index in self.joint_index.items():
            q[leg * JOINTS_PER_LEG + j] = self.client.getJointState(self.robot, index)[0]
        return q

    def foot_position_body(self, leg: int, refresh: bool = False) -> np.ndarray | None:
        """Foot point (end of link3) of `leg` in the body frame, or None if gone.
        `refresh` recomputes link poses after a reset without stepping."""
        index = self.link_index.get((leg, "foot"))
        if index is None:
            return None
        state = self.client.getLinkState(self.robot, index, computeForwardKinematics=int(refresh))
        origin, orn = self.body_pose()
        rot = np.array(self.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return rot.T @ (np.array(state[4]) - origin)

    def reset_joint_angles_rad(self, q) -> None:
        """Teleport the joints (no physics) — for kinematic checks."""
        for (leg, j), index in self.joint_index.items():
            self.client.resetJointState(self.robot, index, float(q[leg * JOINTS_PER_LEG + j]), 0.0)
        self.joints.flush()  # the servos must sense the new angles

    # ------------------------------------------------- the servo bus, as a master
    def bus_transact(self, packet: bytes) -> list[dxl.Packet]:
        """Send instruction bytes on the bus now; return every status that comes back."""
        self.bus.write(packet, self.time_s)
        return dxl.parse_all(self.bus.read())

    def enable_torque(self, enabled: bool = True) -> None:
        """Torque Enable on every servo (one broadcast write)."""
        self.bus_transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_WRITE,
                                                bytes([ITEMS["torque_enable"].address, 0, int(enabled)])))

    def set_joint_targets_rad(self, q) -> None:
        """Goal positions for the present servos from 12 joint angles (one Sync Write)."""
        address = ITEMS["goal_position"].address
        params = bytearray([address, 0, 2, 0])
        for leg in range(NUM_LEGS):
            if not self.damage.has_leg(leg):
                continue
            for j in range(JOINTS_PER_LEG):
                ticks = self.servo_model.rad_to_ticks(float(q[leg * JOINTS_PER_LEG + j]))
                params += bytes([servo_id(leg, j), ticks & 0xFF, ticks >> 8])
        self.bus_transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_WRITE, bytes(params)))

    def close(self) -> None:
        """Disconnect from the physics server and remove the generated files."""
        if self.client is not None:
            self.client.disconnect()
            self.client = None
            self.end_run()
        self._files.cleanup()

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: A file every closed world appends one line to: its simulated seconds
#: (tools/bench_studies.py counts a study's worlds and physics with it, in
#: every worker process). Unset: nothing is written.
TALLY_ENV = "CIQR_SIM_TALLY"


def _tally(simulated_s: float) -> None:
    path = os.environ.get(TALLY_ENV)
    if path:
        with open(path, "a", encoding="ascii") as f:  # one short append: whole lines from any process
            f.write(f"{simulated_s!r}\n")


def _servo_emulator(settings: WorldSettings) -> str:
    """The emulator WorldSettings.servo_emulator asks for: "python" or "native"."""
    choice = settings.servo_emulator
    noisy = settings.bus.noise_byte_error_probability > 0.0
    if choice == "python":
        return "python"
    if choice == "native":
        if noisy:
            raise CiqrError("servo_emulator='native' has no bus noise: use 'python' or 'auto' with "
                            f"noise_byte_error_probability {settings.bus.noise_byte_error_probability}")
        if not native_available():
            raise CiqrError(f"servo_emulator='native': {native_unavailable_reason()}")
        return "native"
    if choice == "auto":
        return "native" if not noisy and native_available() else "python"
    raise CiqrError(f"servo_emulator {choice!r}: choose 'python', 'native' or 'auto'")


def _imu_emulator(settings: WorldSettings) -> str:
    """The IMU emulator WorldSettings.imu_emulator asks for: "python" or "native"."""
    choice = settings.imu_emulator
    has_mag = settings.imu.mag_field_ut is not None
    if choice == "python":
        return "python"
    if choice == "native":
        if has_mag:
            raise CiqrError("imu_emulator='native' has no magnetometer: use 'python' or 'auto' with mag_field_ut set")
        if not native_imu_available():
            raise CiqrError(f"imu_emulator='native': {native_unavailable_reason() or 'the library has no IMU emulator'}")
        return "native"
    if choice == "auto":
        return "native" if not has_mag and native_imu_available() else "python"
    raise CiqrError(f"imu_emulator {choice!r}: choose 'python', 'native' or 'auto'")
