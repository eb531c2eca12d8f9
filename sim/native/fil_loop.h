/*
 * fil_loop: the in-process firmware-in-the-loop's lockstep loop
 * (sim/fil.py, FirmwareInTheLoop.step) in C, for a world stepped natively
 * (bullet_world) and the in-process firmware (libciqr_core.so's fil_t).
 *
 * It does what the Python loop does, in its order and with its values: per
 * physics step the SENSOR_INJECT frames of the IMU samples the last step
 * produced, at the truth sample rate the ground truth (a trajectory row and
 * a POSITION_FIX), the TIME_STEP, and, when that TIME_STEP reaches the
 * firmware's next due time, the delivery of every frame queued so far in one
 * fil_exchange() call, before the step's physics (next-event delivery). The
 * frames are built and framed here (link_frame_encode_raw: the firmware's
 * own CRC-16 and COBS), so no Python runs between the firmware's due times.
 *
 * It hands control back to Python whenever the firmware said something
 * (XFL_OUTPUT: the bytes it sent, before the physics of the step whose
 * delivery it answered, so the host records them with the truth of that
 * moment), and for everything that needs Python (a noise refill of the IMU,
 * a full trajectory buffer). Calling xfl_run() again resumes the loop.
 *
 * Floats go into the frames as Python's struct packs them: (float) of the
 * double, and a finite double too large for a float is refused
 * (XFL_ERR_FLOAT, Python's OverflowError). Times are round-half-even, as
 * Python's round(). tests/python/test_fil_loop.py holds the two loops
 * together, bit for bit.
 *
 * Not linked against the firmware: the binding hands over the addresses of
 * fil_exchange, fil_next_due_us and fil_time_us and the
 * instance.
 */
#ifndef FIL_LOOP_H
#define FIL_LOOP_H

#include <stddef.h>
#include <stdint.h>

#include "bullet_world.h"

/** Frames queued between two deliveries (a delivery is due at every firmware tick). */
#define XFL_QUEUE_BYTES 65536u
/** The firmware's output of one delivery (fil.h's FIL_LINK_TX_BYTES is 16384;
 * a full buffer leaves the rest in the firmware for the binding to pull). */
#define XFL_OUT_BYTES 32768u
/** Trajectory rows (t, x, y, yaw, tilt) held until Python takes them. */
#define XFL_TRAJ_ROWS 256u
#define XFL_TRAJ_DOUBLES 5u

/* xfl_run's results. */
#define XFL_DONE 0         /* all steps done and delivered */
#define XFL_OUTPUT 1       /* a delivery: out_len bytes from the firmware; the step's physics is next */
#define XFL_NEED_NOISE 2   /* refill the IMU's noise, then call again */
#define XFL_TRAJ_FULL 3    /* take the trajectory rows, then call again */
#define XFL_LOST 4         /* a delivery did not bring the firmware to queued_target_us */
#define XFL_ERR_ARG (-1)
#define XFL_ERR_BULLET (-2)
#define XFL_ERR_IMU (-3)   /* more IMU samples in one step than the buffer */
#define XFL_ERR_FLOAT (-4) /* a value too large for a float in a frame */
#define XFL_ERR_QUEUE (-5) /* XFL_QUEUE_BYTES of frames and no delivery due */

/** The firmware's functions (fil.h; or sil_link.h's for a firmware process), by address. */
typedef struct {
    size_t (*exchange)(void *f, const uint8_t *in, size_t in_len, uint8_t *out, size_t out_cap);
    uint32_t (*next_due_us)(const void *f);
    uint32_t (*time_us)(const void *f);
} xfl_firmware_api_t;

/**
 * The loop's state. Python writes the "in" members before a call and reads
 * the "out" ones after it; the rest is private.
 */
typedef struct {
    /* set once (xfl_attach) */
    xlw_world_t *world;
    xfl_firmware_api_t fw_api;
    void *fw;
    /* in, before the first call of a step(): the loop's settings and state */
    double dt_s, boot_s, sample_period_s;
    int send_fix;
    int stop_after_exchange;  /* return after every delivery (Python callbacks may have failed) */
    uint32_t step_flags;      /* a TIME_STEP's flags: ACK_REQ for a firmware in another process */
    /* in and out: the loop's state, as the Python loop keeps it in locals */
    double time_s, next_sample_s;
    uint32_t seq;             /* the link's last seq (16 bits) */
    uint32_t due_us;          /* the firmware's next due time (transport.due_us) */
    uint32_t now_us;          /* firmware time at time_s */
    uint32_t target_us;       /* firmware time after the step under way */
    uint32_t queued_target_us;
    int physics_pending;      /* the step under way has its frames queued, not its physics */
    /* out, counted from zero by each xfl_run() */
    int64_t steps_done, imu_samples, fixes, time_steps;
    /* IMU samples of the last physics step, not yet queued (XLI_SAMPLE_DOUBLES each) */
    double samples[XLI_SAMPLE_DOUBLES * 64];
    size_t n_samples;
    /* trajectory rows not yet taken */
    double traj[XFL_TRAJ_DOUBLES * XFL_TRAJ_ROWS];
    size_t n_traj;
    /* the firmware's output of the last delivery */
    uint8_t out[XFL_OUT_BYTES];
    size_t out_len;
    /* optional CPU timing (the bench's split), and the deliveries since attach */
    int timed;
    double world_cpu_s, exchange_cpu_s;
    int64_t deliveries;
    /* private */
    int pose_valid;           /* pose holds the body pose at time_s */
    double pose_pos[3], pose_orn[4];
    size_t queued;
    uint8_t queue[XFL_QUEUE_BYTES];
} xfl_loop_t;

/** sizeof(xfl_loop_t). */
size_t xfl_loop_size(void);

/** Bind @p loop to a natively stepped world and a firmware instance. Returns 0 or XFL_ERR_ARG. */
int xfl_attach(xfl_loop_t *loop, xlw_world_t *world, const xfl_firmware_api_t *api, void *fw);

/**
 * Run the lockstep loop for @p n more physics steps (FirmwareInTheLoop.step
 * with next-event delivery), then deliver what is queued. Returns XFL_DONE,
 * one of the XFL_ results that ask Python for something (call again with the
 * steps still to do: @p n minus steps_done), or a negative XFL_ERR_.
 * The sample buffer (n_samples) may hold the last step's samples on entry.
 */
int xfl_run(xfl_loop_t *loop, int64_t n);

#endif /* FIL_LOOP_H */
