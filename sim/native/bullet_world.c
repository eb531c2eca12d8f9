/*
 * bullet_world: the native World.step() (bullet_world.h). Every Bullet call
 * here is one that pybullet's Python functions make for the Python loop,
 * with the same arguments in the same order.
 */
#define _POSIX_C_SOURCE 200809L
#include "bullet_world.h"

#include <string.h>
#include <time.h>

size_t xlw_world_size(void) { return sizeof(xlw_world_t); }

static int api_complete(const xlw_bullet_api_t *a)
{
    return a->can_submit_command && a->get_num_joints && a->init_step_simulation && a->request_actual_state &&
           a->submit_and_wait && a->status_type && a->status_actual_state && a->status_actual_state2 &&
           a->joint_control_init && a->set_desired_position && a->set_kp && a->set_desired_velocity && a->set_kd &&
           a->set_maximum_force && a->multiply_transforms;
}

int xlw_attach(xlw_world_t *w, const xlw_bullet_api_t *api, void *client, int body, int position_mode,
               int velocity_mode, size_t n, const int *joint_index, const int *q_index, const int *u_index,
               const double com_to_body[7], xlb_bank_t *bank, xli_imu_t *imu)
{
    if (w == NULL || api == NULL || client == NULL || n > XLW_MAX_JOINTS || (n > 0 && (joint_index == NULL ||
        q_index == NULL || u_index == NULL)) || com_to_body == NULL || bank == NULL || imu == NULL ||
        !api_complete(api) || xlb_external_count(bank) != n) {
        return XLW_ERR_ARG;
    }
    memset(w, 0, sizeof *w);
    w->api = *api;
    w->client = client;
    w->body = body;
    w->position_mode = position_mode;
    w->velocity_mode = velocity_mode;
    w->n = n;
    int num_joints = api->get_num_joints(client, body);
    for (size_t k = 0; k < n; k++) {
        if (joint_index[k] < 0 || joint_index[k] >= num_joints || q_index[k] < 0 || u_index[k] < 0 ||
            q_index[k] >= XLW_MAX_DOF || u_index[k] >= XLW_MAX_DOF) {
            return XLW_ERR_ARG;
        }
        w->joint_index[k] = joint_index[k];
        w->q_index[k] = q_index[k];
        w->u_index[k] = u_index[k];
        double params[3];
        if (xlb_external_params(bank, k, params) != XLB_OK) {
            return XLW_ERR_ARG;
        }
        w->friction_nm[k] = params[0];
        w->kp[k] = params[1];
        w->kd[k] = params[2];
    }
    memcpy(w->com_to_body_pos, com_to_body, sizeof w->com_to_body_pos);
    memcpy(w->com_to_body_orn, com_to_body + 3, sizeof w->com_to_body_orn);
    w->bank = bank;
    w->imu = imu;
    if (!api->can_submit_command(client)) {
        return XLW_ERR_BULLET;
    }
    void *status = api->submit_and_wait(client, api->request_actual_state(client, body));
    return api->status_type(status) == XLW_STATUS_ACTUAL_STATE ? 0 : XLW_ERR_BULLET;
}

/* NativePyBulletJoints._send(): the position group's
 * setJointMotorControlArray, then the velocity group's (relax: target 0,
 * the friction as force, gain 1), each only when it has joints. */
static void send_commands(xlw_world_t *w, uint64_t layout)
{
    const xlw_bullet_api_t *a = &w->api;
    uint32_t pending = (uint32_t)(layout >> 32), position = (uint32_t)layout;
    size_t n_position = 0;
    for (size_t k = 0; k < w->n; k++) {
        n_position += position >> k & 1u;
    }
    if (n_position > 0) {
        void *cmd = a->joint_control_init(w->client, w->body, w->position_mode);
        size_t j = 0;
        for (size_t k = 0; k < w->n; k++) {
            if (!(position >> k & 1u)) {
                continue;
            }
            a->set_desired_position(cmd, w->q_index[k], w->commands[j]);
            a->set_kp(cmd, w->u_index[k], w->kp[k]);
            a->set_desired_velocity(cmd, w->u_index[k], w->commands[n_position + j]);
            a->set_kd(cmd, w->u_index[k], w->kd[k]);
            a->set_maximum_force(cmd, w->u_index[k], w->commands[2 * n_position + j]);
            j++;
        }
        a->submit_and_wait(w->client, cmd);
    }
    uint32_t velocity = pending & ~position;
    if (velocity != 0u) {
        void *cmd = a->joint_control_init(w->client, w->body, w->velocity_mode);
        for (size_t k = 0; k < w->n; k++) {
            if (velocity >> k & 1u) {
                a->set_desired_velocity(cmd, w->u_index[k], 0.0);
                a->set_kd(cmd, w->u_index[k], 1.0);
                a->set_maximum_force(cmd, w->u_index[k], w->friction_nm[k]);
            }
        }
        a->submit_and_wait(w->client, cmd);
    }
}

/* The actual state now: the joints' states to the bank; returns the status (NULL: failed). */
static void *sense(xlw_world_t *w)
{
    const xlw_bullet_api_t *a = &w->api;
    void *status = a->submit_and_wait(w->client, a->request_actual_state(w->client, w->body));
    if (a->status_type(status) != XLW_STATUS_ACTUAL_STATE) {
        return NULL;
    }
    const double *q = NULL, *q_dot = NULL, *motor = NULL;
    if (!a->status_actual_state2(status, NULL, NULL, NULL, NULL, NULL, &q, &q_dot, NULL, NULL, &motor, NULL, NULL) ||
        q == NULL || q_dot == NULL || motor == NULL) {
        return NULL;
    }
    size_t n = w->n;
    for (size_t k = 0; k < n; k++) {
        w->states[k] = q[w->q_index[k]];
        w->states[n + k] = q_dot[w->u_index[k]];
        w->states[2 * n + k] = motor[w->joint_index[k]];
    }
    if (n > 0 && xlb_set_joint_states(w->bank, w->states, n) != XLB_OK) {
        return NULL;
    }
    return status;
}

int xlw_sense(xlw_world_t *w)
{
    if (w == NULL) {
        return XLW_ERR_ARG;
    }
    return sense(w) != NULL ? 0 : XLW_ERR_BULLET;
}

#define UNREADABLE (-100) /* feed_imu: not an xli_observe result */

/* _feed_native_imu(): the base's pose and velocity from @p status, the
 * body origin by pybullet's multiplyTransforms, then the IMU. */
static int feed_imu(xlw_world_t *w, void *status, double time_s, double *samples, size_t room)
{
    const double *q = NULL, *q_dot = NULL;
    if (!w->api.status_actual_state(status, NULL, NULL, NULL, NULL, &q, &q_dot, NULL) || q == NULL ||
        q_dot == NULL) {
        return UNREADABLE;
    }
    double obs[XLI_OBSERVATION_DOUBLES];
    double com_pos[3] = {q[0], q[1], q[2]}, com_orn[4] = {q[3], q[4], q[5], q[6]};
    obs[0] = time_s;
    memcpy(obs + 1, com_pos, sizeof com_pos);
    w->api.multiply_transforms(com_pos, com_orn, w->com_to_body_pos, w->com_to_body_orn, obs + 4, obs + 7);
    memcpy(w->body_pos, obs + 4, sizeof w->body_pos);
    memcpy(w->body_orn, obs + 7, sizeof w->body_orn);
    memcpy(obs + 11, q_dot, 6 * sizeof *q_dot);
    return xli_observe(w->imu, obs, samples, room);
}

int xlw_body_pose(xlw_world_t *w, double pos[3], double orn[4])
{
    if (w == NULL || pos == NULL || orn == NULL) {
        return XLW_ERR_ARG;
    }
    const xlw_bullet_api_t *a = &w->api;
    void *status = a->submit_and_wait(w->client, a->request_actual_state(w->client, w->body));
    const double *q = NULL;
    if (a->status_type(status) != XLW_STATUS_ACTUAL_STATE ||
        !a->status_actual_state(status, NULL, NULL, NULL, NULL, &q, NULL, NULL) || q == NULL) {
        return XLW_ERR_BULLET;
    }
    double com_pos[3] = {q[0], q[1], q[2]}, com_orn[4] = {q[3], q[4], q[5], q[6]};
    a->multiply_transforms(com_pos, com_orn, w->com_to_body_pos, w->com_to_body_orn, pos, orn);
    return 0;
}

static double thread_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int64_t xlw_step(xlw_world_t *w, int64_t n, double dt_s, double *time_s, double *samples, size_t cap,
                 size_t *n_samples, size_t step_room)
{
    if (w == NULL || time_s == NULL || n_samples == NULL || (samples == NULL && cap > 0) || *n_samples > cap) {
        return XLW_ERR_ARG;
    }
    const xlw_bullet_api_t *a = &w->api;
    int64_t done = 0;
    for (; done < n; done++) {
        if (cap - *n_samples < step_room || xli_noise_left(w->imu) < step_room * XLI_NOISE_PER_SAMPLE) {
            break;
        }
        uint64_t layout = xlb_step(w->bank, dt_s, w->commands);
        if (layout != 0u) {
            send_commands(w, layout);
        }
        double t0 = w->time_bullet ? thread_cpu_s() : 0.0;
        void *stepped = a->submit_and_wait(w->client, a->init_step_simulation(w->client));
        if (w->time_bullet) {
            w->bullet_cpu_s += thread_cpu_s() - t0 - w->clock_pair_s;
        }
        if (a->status_type(stepped) != XLW_STATUS_STEPPED) {
            return XLW_ERR_BULLET;
        }
        void *status = sense(w);
        if (status == NULL) {
            return XLW_ERR_BULLET;
        }
        *time_s += dt_s;
        int got = feed_imu(w, status, *time_s, samples + *n_samples * XLI_SAMPLE_DOUBLES, step_room);
        if (got == UNREADABLE) {
            return XLW_ERR_BULLET;
        }
        if (got < 0) {
            return XLW_ERR_IMU; /* more samples in one step than step_room */
        }
        *n_samples += (size_t)got;
    }
    return done;
}

void xlw_time_bullet(xlw_world_t *w, int on)
{
    if (w == NULL) {
        return;
    }
    w->time_bullet = on != 0;
    if (on) {
        double least = 1.0;
        for (int i = 0; i < 200; i++) {
            double t0 = thread_cpu_s();
            double pair = thread_cpu_s() - t0;
            least = pair < least ? pair : least;
        }
        w->clock_pair_s = least;
    }
}

double xlw_clock_pair_s(const xlw_world_t *w) { return w != NULL ? w->clock_pair_s : 0.0; }

double xlw_bullet_cpu_s(const xlw_world_t *w) { return w != NULL ? w->bullet_cpu_s : 0.0; }
