/*
 * bullet_world: World.step() of a world whose servos are native
 * (xl320_bank) and whose IMU is native (imu_emu), in C, with Bullet driven
 * through PyBullet's own C API: no Python between the servos, the physics
 * and the IMU within a step, nor between steps.
 *
 * Each physics step makes the calls the Python loop makes (sim/world.py,
 * NativePyBulletJoints and _feed_native_imu), in its order and with its
 * values: the servos' update, the position-mode joints' motor command and
 * then the velocity-mode ones' (as pybullet's setJointMotorControlArray
 * builds them: b3JointControlCommandInit2 and, per joint, the
 * b3JointControlSet* calls in its order), stepSimulation, one actual-state
 * request whose joint states go to the servos (read from its arrays as
 * b3GetJointState reads them: q[q index], q_dot[u index], the motor force
 * [joint index], without its per-call b3GetJointInfo) and whose base pose and
 * velocity, through b3MultiplyTransforms (pybullet's multiplyTransforms),
 * go to the IMU. pybullet's getJointStates, getBasePositionAndOrientation
 * and getBaseVelocity each send that same request, which only reads
 * (no flags: no forward kinematics), so one serves all three.
 *
 * This library is not linked against PyBullet: the binding
 * (sim/native_world.py) hands over the addresses of PyBullet's exported
 * b3* functions and the physics client's handle. tests/python/
 * test_native_world.py holds the two loops together, bit for bit.
 */
#ifndef BULLET_WORLD_H
#define BULLET_WORLD_H

#include <stddef.h>
#include <stdint.h>

#include "imu_emu.h"
#include "xl320_bank.h"

/** Largest number of external joints (xlb's masks are 32 bits). */
#define XLW_MAX_JOINTS 32u
/** q and u indices b3GetJointState reads (SharedMemoryPublic.h MAX_DEGREE_OF_FREEDOM is larger). */
#define XLW_MAX_DOF 64
/** PyBullet's status of a completed actual-state request and of a step
 * (EnumSharedMemoryServerStatus: CMD_ACTUAL_STATE_UPDATE_COMPLETED,
 * CMD_STEP_FORWARD_SIMULATION_COMPLETED); xlw_attach() checks the first. */
#define XLW_STATUS_ACTUAL_STATE 21
#define XLW_STATUS_STEPPED 26

#define XLW_ERR_ARG (-1)
#define XLW_ERR_BULLET (-2) /* a command did not complete */
#define XLW_ERR_IMU (-3)    /* more IMU samples in one step than step_room */

/** The PyBullet C API functions used, by address (PhysicsClientC_API.h). */
typedef struct {
    int (*can_submit_command)(void *client);
    int (*get_num_joints)(void *client, int body);
    void *(*init_step_simulation)(void *client);
    void *(*request_actual_state)(void *client, int body);
    void *(*submit_and_wait)(void *client, void *command);
    int (*status_type)(void *status);
    int (*status_actual_state)(void *status, int *body, int *num_q, int *num_u, const double **root_inertial,
                               const double **q, const double **q_dot, const double **reaction_forces);
    int (*status_actual_state2)(void *status, int *body, int *num_links, int *num_q, int *num_u,
                                const double **root_inertial, const double **q, const double **q_dot,
                                const double **reaction_forces, const double **link_inertial,
                                const double **joint_motor_forces, const double **link_states,
                                const double **link_velocities);
    void *(*joint_control_init)(void *client, int body, int control_mode);
    int (*set_desired_position)(void *command, int q_index, double value);
    int (*set_kp)(void *command, int u_index, double value);
    int (*set_desired_velocity)(void *command, int u_index, double value);
    int (*set_kd)(void *command, int u_index, double value);
    int (*set_maximum_force)(void *command, int u_index, double value);
    void (*multiply_transforms)(const double pos_a[3], const double orn_a[4], const double pos_b[3],
                                const double orn_b[4], double out_pos[3], double out_orn[4]);
} xlw_bullet_api_t;

/** One world's stepping state (caller-owned). */
typedef struct {
    xlw_bullet_api_t api;
    void *client;
    int body;
    int position_mode, velocity_mode;          /* pybullet.POSITION_CONTROL, VELOCITY_CONTROL */
    size_t n;                                  /* external joints, slot order */
    int joint_index[XLW_MAX_JOINTS], q_index[XLW_MAX_JOINTS], u_index[XLW_MAX_JOINTS];
    double friction_nm[XLW_MAX_JOINTS], kp[XLW_MAX_JOINTS], kd[XLW_MAX_JOINTS];
    double com_to_body_pos[3], com_to_body_orn[4];
    xlb_bank_t *bank;
    xli_imu_t *imu;
    double commands[3 * XLW_MAX_JOINTS], states[3 * XLW_MAX_JOINTS];
    double body_pos[3], body_orn[4];           /* the body origin's pose after the last step (xlw_step) */
    int time_bullet;                           /* xlw_time_bullet() */
    double bullet_cpu_s;                       /* CPU time inside stepSimulation (xlw_step) */
    double clock_pair_s;                       /* what two clock reads add to an interval (subtracted) */
} xlw_world_t;

size_t xlw_world_size(void);

/**
 * Bind a world: @p api and @p client (PyBullet's handle of the world's
 * physics client), @p body, the @p n external joints' Bullet joint, q and
 * u indices (slot order, as the bank's), the base's centre of mass to body
 * frame transform (pos[3], orn[4]), the bank and the IMU. The joints'
 * fixed parameters are read from the bank. Checks the client answers an
 * actual-state request with XLW_STATUS_ACTUAL_STATE and has the body's
 * joints. Returns 0 or a negative XLW_ERR_.
 */
int xlw_attach(xlw_world_t *w, const xlw_bullet_api_t *api, void *client, int body, int position_mode,
               int velocity_mode, size_t n, const int *joint_index, const int *q_index, const int *u_index,
               const double com_to_body[7], xlb_bank_t *bank, xli_imu_t *imu);

/**
 * Up to @p n physics steps of dt_s each: servos, motor commands, physics,
 * joint states to the servos, IMU. *@p time_s advances by dt_s per step (as
 * World.time_s does). IMU samples go to @p samples (XLI_SAMPLE_DOUBLES
 * each, *@p n_samples of the @p cap already there on entry, updated).
 * Stops early, before a step, when the IMU would need more noise or more
 * room than a step may take (@p step_room samples): the caller refills or
 * empties and calls again. Returns the steps done, or a negative XLW_ERR_.
 */
int64_t xlw_step(xlw_world_t *w, int64_t n, double dt_s, double *time_s, double *samples, size_t cap,
                 size_t *n_samples, size_t step_room);

/** The joints' present states to the bank (NativePyBulletJoints.sense). Returns 0 or XLW_ERR_. */
int xlw_sense(xlw_world_t *w);

/**
 * The body origin's pose now (World.body_pose_tuples(): the base's pose
 * from an actual-state request, through pybullet's multiplyTransforms).
 * Returns 0 or XLW_ERR_.
 */
int xlw_body_pose(xlw_world_t *w, double pos[3], double orn[4]);

/** Whether xlw_step times its stepSimulation calls (two clock reads a
 * step, for the bench: off by default). Turning it on measures what a pair
 * of clock reads adds to an interval (the least of 200 back-to-back pairs,
 * about 0.4 us), which each timed step then leaves out. */
void xlw_time_bullet(xlw_world_t *w, int on);
/** What a pair of clock reads adds to a timed interval (xlw_time_bullet). */
double xlw_clock_pair_s(const xlw_world_t *w);
/** CPU seconds spent inside stepSimulation by xlw_step while timed. */
double xlw_bullet_cpu_s(const xlw_world_t *w);

#endif /* BULLET_WORLD_H */
