"""The PyBullet world of CIQR: the robot model, damage cases, the Dynamixel
servo-bus emulator, the IMU emulator and the firmware-in-the-loop bridges.

    world.World / WorldSettings    plane + robot + servo bus + IMU, lockstep stepping
    robot_model.load_robot()       sim/robots/*.toml -> RobotParams; write_urdf()
    damage.damage_case()           none, A-D, lost1-lost3 (which legs: see damage.py)
    servo_bus.ServoBus             Protocol 2.0 bus of emulated XL-320s (xl320.Xl320Servo)
    native_bus.NativeServoBus      its bit-identical C twin (sim/native), chosen by WorldSettings
    dxl_protocol                   the servo side's own packet codec (CRC, stuffing, parser)
    joint_backend                  what a servo drives: PyBullet joint or a physics-free model
    imu.ImuEmulator                gyro (deg/s) and accelerometer (g) with noise and bias
    pty_bus.PtyServoBus            the bus on a pseudo-terminal, physics in real time
"""
