/**
 * @file ctrl.h
 * @brief The firmware application: scheduler, modes (idle, stand, trot,
 *        crawl, mudskipper fins, SLMIC, sequence), damage mask, servo fault
 *        detection, parameters, Q-table persistence and the host link
 *        (paper Sect. 3, Fig. 12-13; link spec firmware/lib/link/README.md).
 *
 * The same code runs on the board, in the POSIX (SIL) program and under the
 * unit tests; only the hal.h port differs. All state lives in a caller-owned
 * ctrl_t (no heap, no globals except the one instance behind ctrl_app_*()).
 *
 * ---- One control tick (ctrl.rate_hz, default 200 Hz) ------------------------
 *
 * 200 Hz is the bus's pace: a sync write and a sync read of twelve XL-320s
 * take about 4 ms at 1 Mbps (249 Hz at most), and at 200 Hz the servos follow
 * the gaits' curves instead of 20 ms steps, and the fault rules see 20 polls
 * in 100 ms (an intermittent servo is named within that).
 *
 *   gait targets of the mode (deg) -> lost legs folded -> slew-rate limit
 *   (safety.max_speed_dps) -> kin_clamp_deg() (joint limits, always) ->
 *   XL-320 ticks -> ONE sync write of Goal Position to the driven servos
 *   (only while armed) -> ONE sync read of Present Position(37) .. Hardware
 *   Error Status(50), 14 bytes, from the servos not marked failed -> fault
 *   detection. IMU samples are fused as they arrive (hal_imu_read(), or
 *   SENSOR_INJECT); telemetry goes out at telem.rate_hz. Time comparisons are
 *   wrap-safe. A tick that starts a whole period late counts as an overrun
 *   and the schedule resynchronises instead of running a burst of ticks.
 *   Telemetry keeps its cadence instead: frames due during a late poll go
 *   out one a poll, up to CTRL_TELEM_CATCHUP_US behind, so the host gets the
 *   rate it asked for (every frame's time_ms is its own: one sent in the
 *   millisecond of the last is stamped one ms on).
 *
 * Lockstep (HAL_FLAG_LOCKSTEP): TIME_STEP(advance) moves the clock task by
 * task with hal_time_advance(), running each tick at its own due time, and
 * only then acknowledges, so the servo commands of the interval are on the
 * bus when the simulator reads it. The first tick is due one period after
 * ctrl_init(): nothing runs before the first TIME_STEP.
 *
 * ---- Servos -------------------------------------------------------------------
 *
 * Start-up: torque off by broadcast, each ID 1..12 pinged (model 350 wanted),
 * Return Delay Time set to bus.return_delay_us. A servo that does not answer
 * (or is another model) is marked failed (SERVO_FAULT event, reason 1 or 3).
 * While disarmed, one failed servo is pinged again every 0.2 s; one that
 * answers as a healthy XL-320 (no hardware error, not over temperature) is
 * recovered (SERVO_RECOVERED), so a bus connected after boot, or a servo
 * that cooled down, is picked up before the robot is armed. (A joint that
 * failed by tracking is taken back too and fails again if still stuck.)
 *
 * Fault detection, per servo (bit i = joint index i = servo ID i + 1):
 *  - no usable answer in fault.no_reply_n consecutive sync reads (8: 40 ms
 *    at 200 Hz; a servo losing half its answers is then named intermittent,
 *    not silent, unless its first 8 polls are all lost: 1 in 256). The XL-320
 *    chain rule applies: once a listed servo stays silent none of the later
 *    ones answers, so only the FIRST missing ID in request order is counted
 *    (the suspect); the silent servos after it are victims and are not
 *    counted. The suspect is then left out and the victims answer again.
 *    Reason 1 (no response), or 3 (communication) when it answered with an
 *    error number or a wrong length;
 *  - a hardware error: the status alert bit or Hardware Error Status != 0,
 *    at once (reason 2, the Hardware Error Status register in detail bits
 *    8..15);
 *  - over temperature: Present Temperature > fault.temp_c, at once (reason 2
 *    with the XL-320's overheating bit 0x02 in the byte: the firmware trips
 *    before the servo's own limit would);
 *  - tracking: while armed, |present - goal| > fault.track_deg for
 *    fault.track_ms without a break (reason 4): a stuck or overloaded joint;
 *  - jammed: while armed, the goal is away from the joint (|goal - present|
 *    > fault.jam_deg), the joint has not moved by CTRL_JAM_MOVE_DEG for
 *    fault.jam_ms and the gap has grown by CTRL_JAM_MOVE_DEG meanwhile (the
 *    goal moves on, the joint does not: reason 5). A joint that moves starts
 *    the excursion again from where it is (CTRL_JAM_MOVE_DEG is 1 deg);
 *    polls with Present Load >= fault.jam_load_pct % (a leg stalled at its
 *    torque limit under the body's weight: the tracking rule and the
 *    servo's own overload error are there for a stall that lasts) or with
 *    a Present Speed of a joint in motion (>= 1.1 rpm) do not fail it;
 *  - intermittent: fault.flaky_n or more of its last 16 polls missed as the
 *    suspect while a servo before it in the same poll answered, with an
 *    answer between the misses (reason 6; 0 = off): a servo whose answers
 *    come and go never makes fault.no_reply_n consecutive misses, and one
 *    whose misses are a single run has gone silent (reason 1). A poll whose
 *    first servo is silent could be a stalled bus or host, and a poll with
 *    noise on the bus (a CRC error or bytes outside any packet) could have
 *    eaten the answer: neither counts. The sync read's ID order rotates by
 *    one joint every poll, so no servo is always first.
 * A failed servo is marked in servo_fault and its joint in the damage mask
 * (its leg is no longer complete), reported by EVENT SERVO_FAULT and in
 * TELEMETRY/INFO, torqued off by a one-servo sync write, and left out of
 * every later sync read and write. With fault.auto_recover set, a fault while
 * armed and moving (mode != IDLE) switches to fault.recover_mode (default
 * SLMIC) by itself, or IDLE if that mode cannot run on the legs left.
 *
 * ---- Legs, damage and fins ------------------------------------------------------
 *
 * Damage mask = DAMAGE_SET (lost legs, failed joints) plus failed servos.
 *  - A leg is COMPLETE when it is not declared lost and its three servos
 *    work: STAND, TROT, CRAWL and SEQUENCE drive complete legs, and every
 *    other leg gets the fold pose on whichever of its servos still work.
 *  - A leg is a FIN when it is not declared lost and its hip yaw and hip
 *    pitch work (Eq. 17-18 need only those two; a lost knee or shank, case D,
 *    leaves a usable fin). MUD and SLMIC run on fin legs.
 * No goal is ever sent to a failed or damaged servo; a joint DAMAGE_SET
 * declares failed is torqued off, as a detected fault is. A declared-lost
 * leg whose servos still answer is driven into the fold pose. TROT, STAND
 * and SEQUENCE run on whatever is left (the damaged robot's trotting
 * baseline of Fig. 20); CRAWL needs a complete leg (crawl.leg, or the first
 * one for 255), MUD and SLMIC a fin leg: MODE_SET answers STATE otherwise.
 *
 * Fin choice (ctrl_choose_fins()), from the fin legs: the front pair (FL, FR);
 * else the rear pair (RL, RR); else a diagonal pair (a left and a right leg);
 * L1 is always the left leg of such a pair, L2 the right one. Else two legs
 * on the same side, L1 = the front one. With three fin legs a same-row pair
 * always exists, the third leg holds the support pose. With a single fin leg
 * it is both fins' leg and runs the width of its own side's slot (L1's for a
 * left leg, L2's for a right leg). With none, every leg folds.
 *
 * MUD feedback (Fig. 12), evaluated once per fin cycle (a loop of Eq. 17 is a
 * closed curve only with a constant w_m over its period):
 *     yaw_err = wrap(yaw - heading_ref)        (deg, + = turned left, CCW)
 *     w(leg)  = clamp(w0 + s(leg) k yaw_err, 0, w_max),  s = +1 left, -1 right
 * which for the usual pair is w_m1 = w0 + k yaw_err (L1, left) and
 * w_m2 = w0 - k yaw_err (L2, right). Sign: gait_mud() moves each fin foot
 * forward while lifted and back while pressed down, so a wider loop pushes
 * its side of the body forward harder. A robot that turned left
 * (yaw_err > 0) must turn right (clockwise), which needs more forward thrust
 * on the LEFT side: w_m1 grows, w_m2 shrinks. Table 4's A0 = (4, 1) is the
 * same rule in the learner (L1 wider turns right). The same per-side rule
 * covers the same-side pair (both fins of a side change together, which is
 * what steers it) and the single leg. The simulator confirms the sign.
 *
 * ---- SLMIC (Fig. 13) ------------------------------------------------------------
 *
 * Heading readiness: MUD and SLMIC steer by the heading, so a MODE_SET to
 * either is accepted at once but the robot stands (the STAND pose, the AHRS
 * still learning its gyro bias) until ctrl_heading_ready(): levelled, past
 * the start-up gain ramp, gyro bias estimated. Then the gait starts and its
 * desired heading is taken. INFO (CTRL_FLAG_HEADING_*) and TELEMETRY
 * (heading_ready, heading_wait) report it. TROT, CRAWL and SEQUENCE do not wait.
 *
 * One Q step per fin cycle, at each fin-period boundary while armed:
 * ql_end(err, progress) closes the cycle just run, then ql_begin(err)
 * picks the next action (the action's row of the slmic.aN_w*_deg table:
 * w = slmic.w_gain (slmic.base_deg + entry), at most mud.w_max_deg). err is
 * the yaw error, or with slmic.slip_comp and fresh position fixes the course
 * error: yaw error plus the slip (travel direction - heading) measured over
 * the fin cycles (TELEMETRY course_fix). With slmic.episodes, a step into
 * S0/S6 ends a learning episode (QL_RULE_TERMINAL_EDGES), and so does every
 * slmic.episode_len-th step; the next episode's desired heading is where the
 * robot travels now, offset by +-slmic.start_off_deg in turn. A SLMIC that
 * fault.auto_recover started keeps the course of the gait it replaced and
 * never re-centres it (hold_course). A mode
 * change, a disarm or a change of the fin legs cancels the open cycle
 * (ql_cancel). Learning ends when the table has slmic.steps updates
 * (0 = never): EVENT LEARNING_FINISHED, then the greedy policy runs. The
 * learning settings are the robot's parameters (slmic.*): they are applied to
 * every table in use (loaded from flash, set by QTABLE_SET, or changed live);
 * the Q-values, step count, epsilon_now and generator state are kept. A fresh
 * table is made with origin QL_ORIGIN_SIM in lockstep, QL_ORIGIN_ROBOT
 * otherwise, for robot.geometry_id (a table of another geometry is refused).
 *
 * Progress (the distance d of Eq. 24) over a fin cycle:
 *  - with a fresh POSITION_FIX (quality > 0, received within
 *    pos.fix_timeout_ms) at both ends of the cycle: the displacement between
 *    them projected on the desired heading (ql_progress_cm()). The desired
 *    heading in the fix's world frame is heading_ref plus the offset
 *    (fix heading - AHRS yaw) of the last fix with a valid heading, 0 until
 *    one arrives (the simulator's world x is the robot's start direction);
 *  - otherwise (no camera, no simulator): a nominal per-cycle stride times
 *    cos(yaw_err), slmic.stride_cm * cos(yaw_err), and the position estimate
 *    is dead-reckoned with it (pos_source ODOMETRY). This is heading-only
 *    learning: R_a becomes a smooth function of the heading and R_s of
 *    Table 3 dominates, so the table learns to steer straight but cannot
 *    tell a fast action from a slow one, nor see the robot going backward or
 *    slipping; it is good for holding a course, not for learning speed.
 *
 * The Q-table is saved to HAL_STORE_QTABLE on QTABLE_SAVE (refused while
 * armed, as PARAM_SAVE) and when learning ends. That automatic save happens
 * between two ticks: at once in lockstep (flash costs no simulated time),
 * otherwise at the next disarm, because an erase stalls the board's CPU for
 * hundreds of ms (store.h). The store's two slots make every save atomic.
 *
 * ---- Damage library -------------------------------------------------------------
 *
 * Behind the table in use, the Q-table area keeps CTRL_LIBRARY_SLOTS tables
 * keyed by damage: LIBRARY_SET fills or clears a slot (saved at once, refused
 * while armed), LIBRARY_GET reads one or the index. The key is one byte:
 * bits 0-3 the dead legs (bit = leg: 0 FL, 1 FR, 2 RL, 3 RR), bits 4-7 the
 * legs (still there) whose limb (link3) is lost. The paper's cases: A and
 * lost1 0x08 (RR), B and lost2 0x0C (RL RR), C 0x06 (FR RL), D 0x2C (RL RR,
 * FR's limb), lost3 0x0E (FR RL RR). At least one leg is dead and one is left.
 *
 * When fault.auto_recover switches a walking robot to SLMIC, the detected
 * damage is the key of ctrl_lost_legs() (a leg with any failed joint, or
 * lost by DAMAGE_SET, is dead; a lost limb cannot be sensed, so its bits
 * are 0). The slot taken is the one with the same dead legs: the exact key,
 * else the one adding the fewest lost limbs (lowest slot on a tie). A table
 * for other dead legs is never taken: its actions steer other fins. With a
 * match its table replaces the one in use (the checks of QTABLE_SET) and
 * learning goes on from it online; EVENT LIBRARY_TABLE says which (arg key,
 * detail slot). Without one the table in use stays, as without a library.
 *
 * The area's record (payload of the HAL_STORE_QTABLE store, little-endian):
 *
 *     0  QL_BLOB_SIZE   the table in use (ql_export), all 0 if none saved
 *   264  12             library header: u32 "CQLB", u8 version 1,
 *                       u8 slots, u16 entry bytes, u32 0
 *   276  slots x 272    entries: u8 used (1), u8 key, u16 blob length
 *                       (264), u32 0, then the blob (all 0 when empty)
 *
 * A record of the table alone (no library yet, and every record from before
 * the library) is its first 264 bytes. A slot write is one patched store
 * save (store_save_patched): a power cut leaves the old record or the new
 * one, so the other slots and the table in use are never touched.
 *
 * ---- Safety ---------------------------------------------------------------------
 *
 * Torque is on only after ARM, which reads the positions first and starts
 * from them, so nothing jumps (goals first, then Torque Enable by one sync
 * write; a servo that never gave a position is left limp), and off
 * at DISARM (broadcast write). ARM answers STATE when no servo can be
 * driven; a faulted servo does not block it (it is part of the damage the
 * robot is meant to carry on with). Joint limits are always
 * clamped. A host link silent for link.timeout_ms (any valid frame counts as
 * activity; 0 = never) triggers link.on_silence: 0 keep going, 1 stop and
 * hold (mode IDLE, still armed, holding position), 2 stop and disarm.
 *
 * ---- Stores and flags -----------------------------------------------------------
 *
 * A missing or corrupt store never stops the firmware: it runs on defaults
 * and says so in INFO's board_flags (HAL_FLAG_* of the port, plus the
 * CTRL_FLAG_* bits below) and by EVENT PARAMS_LOADED / LOG.
 */
#ifndef CTRL_H
#define CTRL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "ahrs.h"
#include "ciqr_err.h"
#include "ciqr_robot.h"
#include "dxl.h"
#include "gait.h"
#include "hal.h"
#include "link.h"
#include "params.h"
#include "qlearn.h"
#include "store.h"

/* ---- damage library (HAL_STORE_QTABLE, after the table in use) ---- */

/** Tables the library holds (the paper's damage cases have 5 distinct keys). */
#define CTRL_LIBRARY_SLOTS 6u
/** Dead legs of a damage key (bit = leg). */
#define CTRL_KEY_LEGS(key) ((uint8_t)((key) & 0x0Fu))
/** Legs of a damage key whose limb (link3) is lost. */
#define CTRL_KEY_LIMBS(key) ((uint8_t)(((key) >> 4) & 0x0Fu))
/** No library slot loaded (ctrl_fins_t.library_key). */
#define CTRL_LIBRARY_NONE 0xFFu
#define CTRL_LIBRARY_HEADER_BYTES 12u
#define CTRL_LIBRARY_ENTRY_HEADER_BYTES 8u
#define CTRL_LIBRARY_ENTRY_BYTES (CTRL_LIBRARY_ENTRY_HEADER_BYTES + QL_BLOB_SIZE)
#define CTRL_LIBRARY_ENTRIES_OFFSET (QL_BLOB_SIZE + CTRL_LIBRARY_HEADER_BYTES)
/** Bytes of the Q-table area's record with the library (1908); a board's area must hold it. */
#define CTRL_QTABLE_RECORD_BYTES (CTRL_LIBRARY_ENTRIES_OFFSET + CTRL_LIBRARY_SLOTS * CTRL_LIBRARY_ENTRY_BYTES)

/* ---- INFO board_flags bits added by the application (above the HAL's) ---- */

/** The parameters did not come from flash (none stored, unreadable or rejected) and were not saved since. */
#define CTRL_FLAG_PARAMS_DEFAULT (1u << 16)
/** The Q-table is fresh (none stored, corrupt, or another geometry), not imported or saved since. */
#define CTRL_FLAG_QTABLE_DEFAULT (1u << 17)
/** A store slot was found corrupt at boot (the other slot, or defaults, used). */
#define CTRL_FLAG_STORE_CORRUPT (1u << 18)
/** The heading can be trusted: the AHRS has levelled and finished its start-up, and the gyro bias is estimated. */
#define CTRL_FLAG_HEADING_READY (1u << 19)
/** A heading-steered mode (MUD, SLMIC) was asked for and the robot stands until CTRL_FLAG_HEADING_READY. */
#define CTRL_FLAG_HEADING_WAIT (1u << 20)

/* ---- parameter table (indices of ctrl_params(); names in ctrl_params.c) ---- */

typedef enum {
    CTRL_P_CTRL_RATE = 0,  /**< ctrl.rate_hz */
    CTRL_P_TELEM_RATE,     /**< telem.rate_hz */
    CTRL_P_TROT_PERIOD,    /**< trot.period_s */
    CTRL_P_TROT_STRIDE,    /**< trot.stride_deg */
    CTRL_P_TROT_LIFT,      /**< trot.lift_deg */
    CTRL_P_TROT_TURN,      /**< trot.turn_deg */
    CTRL_P_CRAWL_PERIOD,   /**< crawl.period_s */
    CTRL_P_CRAWL_LEG,      /**< crawl.leg */
    CTRL_P_CRAWL_AMP2,     /**< crawl.amp2_deg */
    CTRL_P_CRAWL_AMP3,     /**< crawl.amp3_deg */
    CTRL_P_CRAWL_OFF3,     /**< crawl.off3_deg */
    CTRL_P_MUD_PERIOD,     /**< mud.period_s */
    CTRL_P_MUD_HM,         /**< mud.h_m_deg */
    CTRL_P_MUD_W0,         /**< mud.w0_deg */
    CTRL_P_MUD_K,          /**< mud.k */
    CTRL_P_MUD_WMAX,       /**< mud.w_max_deg */
    CTRL_P_SL_ALPHA,       /**< slmic.alpha */
    CTRL_P_SL_GAMMA,       /**< slmic.gamma */
    CTRL_P_SL_EPS,         /**< slmic.epsilon */
    CTRL_P_SL_DECAY,       /**< slmic.decay */
    CTRL_P_SL_EPS_MIN,     /**< slmic.eps_min */
    CTRL_P_SL_BASE,        /**< slmic.base_deg */
    CTRL_P_SL_TARGET,      /**< slmic.target_cm */
    CTRL_P_SL_DEADBAND,    /**< slmic.deadband_cm */
    CTRL_P_SL_SEED,        /**< slmic.seed */
    CTRL_P_SL_STEPS,       /**< slmic.steps */
    CTRL_P_SL_WGAIN,       /**< slmic.w_gain */
    CTRL_P_SL_STRIDE,      /**< slmic.stride_cm */
    CTRL_P_SEQ_HOLD,       /**< seq.hold_s */
    CTRL_P_F_NOREPLY,      /**< fault.no_reply_n */
    CTRL_P_F_TRACK_DEG,    /**< fault.track_deg */
    CTRL_P_F_TRACK_MS,     /**< fault.track_ms */
    CTRL_P_F_TEMP,         /**< fault.temp_c */
    CTRL_P_F_AUTO,         /**< fault.auto_recover */
    CTRL_P_F_MODE,         /**< fault.recover_mode */
    CTRL_P_LINK_TIMEOUT,   /**< link.timeout_ms */
    CTRL_P_LINK_SILENCE,   /**< link.on_silence */
    CTRL_P_MAX_SPEED,      /**< safety.max_speed_dps */
    CTRL_P_AHRS_GAIN,      /**< ahrs.gain */
    CTRL_P_AHRS_REJ_G,     /**< ahrs.rej_g */
    CTRL_P_AHRS_REJ_DEG,   /**< ahrs.rej_deg */
    CTRL_P_BUS_DELAY,      /**< bus.return_delay_us */
    CTRL_P_BUS_TIMEOUT,    /**< bus.timeout_us */
    CTRL_P_GEOMETRY,       /**< robot.geometry_id */
    CTRL_P_POS_TIMEOUT,    /**< pos.fix_timeout_ms */
    CTRL_P_SL_A0_W1,      /**< slmic.a0_w1_deg */
    CTRL_P_SL_A0_W2,      /**< slmic.a0_w2_deg */
    CTRL_P_SL_A1_W1,      /**< slmic.a1_w1_deg */
    CTRL_P_SL_A1_W2,      /**< slmic.a1_w2_deg */
    CTRL_P_SL_A2_W1,      /**< slmic.a2_w1_deg */
    CTRL_P_SL_A2_W2,      /**< slmic.a2_w2_deg */
    CTRL_P_SL_A3_W1,      /**< slmic.a3_w1_deg */
    CTRL_P_SL_A3_W2,      /**< slmic.a3_w2_deg */
    CTRL_P_SL_A4_W1,      /**< slmic.a4_w1_deg */
    CTRL_P_SL_A4_W2,      /**< slmic.a4_w2_deg */
    CTRL_P_SL_A5_W1,      /**< slmic.a5_w1_deg */
    CTRL_P_SL_A5_W2,      /**< slmic.a5_w2_deg */
    CTRL_P_SL_A6_W1,      /**< slmic.a6_w1_deg */
    CTRL_P_SL_A6_W2,      /**< slmic.a6_w2_deg */
    CTRL_P_SL_LINEAR,     /**< slmic.reward_linear */
    CTRL_P_SL_EPISODES,   /**< slmic.episodes */
    CTRL_P_SL_QINIT,      /**< slmic.q_init */
    CTRL_P_SL_SLIP,       /**< slmic.slip_comp */
    CTRL_P_AHRS_STILL_G,  /**< ahrs.still_g */
    CTRL_P_SL_START_OFF,  /**< slmic.start_off_deg */
    CTRL_P_SL_EPISODE_LEN, /**< slmic.episode_len */
    CTRL_P_MAG_HARD_X,     /**< mag.hard_x_ut: magnetometer hard-iron offset (ahrs_mag_calibration_t) */
    CTRL_P_MAG_HARD_Y,     /**< mag.hard_y_ut */
    CTRL_P_MAG_HARD_Z,     /**< mag.hard_z_ut */
    CTRL_P_MAG_SOFT_XX,    /**< mag.soft_xx: soft-iron matrix, symmetric */
    CTRL_P_MAG_SOFT_XY,    /**< mag.soft_xy */
    CTRL_P_MAG_SOFT_XZ,    /**< mag.soft_xz */
    CTRL_P_MAG_SOFT_YY,    /**< mag.soft_yy */
    CTRL_P_MAG_SOFT_YZ,    /**< mag.soft_yz */
    CTRL_P_MAG_SOFT_ZZ,    /**< mag.soft_zz */
    CTRL_P_AHRS_MAG_REJ,   /**< ahrs.mag_rej_deg */
    CTRL_P_AHRS_MAG_FIELD, /**< ahrs.mag_field */
    CTRL_P_AHRS_MAG_DIP,   /**< ahrs.mag_dip_deg */
    CTRL_P_AHRS_MAG_RATE,  /**< ahrs.mag_rate_dps */
    CTRL_P_AHRS_MAG_RELEARN, /**< ahrs.mag_relearn_s */
    CTRL_P_F_JAM_DEG,      /**< fault.jam_deg */
    CTRL_P_F_JAM_MS,       /**< fault.jam_ms */
    CTRL_P_F_FLAKY_N,      /**< fault.flaky_n */
    CTRL_P_F_JAM_LOAD,     /**< fault.jam_load_pct */
    CTRL_P_SL_HEADING_LINEAR, /**< slmic.heading_linear */
    CTRL_P_SL_EDGE_REFLEX, /**< slmic.edge_reflex */
    CTRL_P_LINK_BAUD,      /**< link.baud */
    CTRL_P_SL_TARGET_AUTO, /**< slmic.target_auto */
    CTRL_PARAM_COUNT
} ctrl_param_t;

/** The application's parameter table (const, in flash). */
extern const params_desc_t ctrl_param_table[CTRL_PARAM_COUNT];

/** Highest TELEMETRY_CONFIG rate accepted, Hz (RANGE above, detail = this):
 * the highest control rate (ctrl.rate_hz). A 200 Hz stream needs the link at
 * 1 Mbaud (link.baud): a frame is about 190 bytes. */
#define CTRL_TELEM_RATE_MAX_HZ 200u
/** How late telemetry may fall and still catch up frame by frame, us. */
#define CTRL_TELEM_CATCHUP_US 100000u

/* ---- sizes ---------------------------------------------------------------- */

/** The one transmit buffer: the largest link frame (servo bus packets are smaller). */
#define CTRL_TX_BUF_LEN LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN)
/** Bytes read per servo in the tick's sync read: Present Position(37) .. Hardware Error Status(50). */
#define CTRL_READ_ADDR 37u
#define CTRL_READ_LEN 14u
/** Parameter blob of this table. */
#define CTRL_PARAM_BLOB_MAX PARAMS_BLOB_SIZE_MAX(CTRL_PARAM_COUNT)

/** What the servo side keeps per joint (index = CIQR_JOINT_INDEX). */
typedef struct {
    float cmd_deg[CIQR_NUM_JOINTS];       /**< last command after slew and clamp */
    float target_deg[CIQR_NUM_JOINTS];    /**< last gait target */
    float present_deg[CIQR_NUM_JOINTS];   /**< last reading (valid per present_mask) */
    uint32_t track_since_us[CIQR_NUM_JOINTS]; /**< start of a tracking excursion */
    uint8_t bad_polls[CIQR_NUM_JOINTS];   /**< consecutive unusable answers as the suspect */
    uint16_t fault_mask;    /**< servos marked failed */
    uint16_t present_mask;  /**< servos with a reading from the last poll */
    uint16_t seen_mask;     /**< servos that ever gave a reading (present_deg is their last) */
    uint16_t responding;    /**< servos that answered the last poll */
    uint16_t goal_mask;     /**< servos sent a goal in the last tick */
    uint16_t tracking_mask; /**< servos in a tracking excursion (track_since_us valid) */
    uint8_t probe_next;     /**< round robin of the disarmed re-probe */
    uint32_t probe_due_us;
    /* Jam detection (a servo that answers but does not follow a moving goal). */
    uint16_t jam_mask;                      /**< servos in a jam excursion (jam_* valid) */
    float jam_present_deg[CIQR_NUM_JOINTS]; /**< where the joint was when the excursion began */
    float jam_cmd_deg[CIQR_NUM_JOINTS];     /**< the goal when the excursion began */
    uint32_t jam_since_us[CIQR_NUM_JOINTS];
    /* Intermittent detection: 1 bits are the polls of the last 16 it missed as the suspect. */
    uint16_t miss_history[CIQR_NUM_JOINTS];
    uint8_t poll_first; /**< joint the next sync read's ID list starts at (it rotates) */
    /* The CRC of the sync read of all twelve from each first joint, once it has been
     * encoded (bit j of poll_crc_known): the same bytes every time (dxl_sync_read_encode_known). */
    uint16_t poll_crc_known;
    uint16_t poll_crc[CIQR_NUM_JOINTS];
    /* The tick's goal write, laid out once for goal_pkt_mask (dxl_encode_sync_write_head),
     * then only its values and CRC each tick (dxl_encode_sync_write_fill). */
    uint16_t goal_pkt_mask; /**< the servos goal_pkt is laid out for (0: none yet) */
    uint8_t goal_pkt_len;
    uint8_t goal_pkt[DXL_HEADER_SIZE + 5u + CIQR_NUM_JOINTS * 3u + DXL_CRC_SIZE];
} ctrl_servos_t;

/** SLMIC / MUD fin state. */
typedef struct {
    ql_learner_t ql;
    gait_fins_t fins;          /**< legs and widths in use */
    uint8_t fin_count;         /**< distinct fin legs (0, 1, 2) */
    bool cycle_open;           /**< a Q step is running (ql_begin done) */
    bool cycle_pending;        /**< start a fin cycle at the next tick (mode start, fins changed) */
    bool learning_done;        /**< slmic.steps reached */
    bool save_pending;         /**< learning ended while armed: save at the next disarm */
    uint8_t state;             /**< Q-state of the running cycle, LINK_SLMIC_NONE if none */
    uint8_t action;            /**< Q-action of the running cycle, LINK_SLMIC_NONE if none */
    float reward;              /**< last reward */
    float cyc_x_m, cyc_y_m;    /**< position at the start of the cycle */
    bool cyc_from_fix;         /**< ... taken from a fresh fix */
    float cyc_yaw_deg;         /**< AHRS yaw at the start of the cycle */
    float slip_deg;            /**< travel direction - yaw, filtered over fin cycles (valid: slip_cycles > 0) */
    uint8_t slip_cycles;       /**< fin cycles slip_deg was measured over since the gait started (saturates) */
    uint32_t episodes;         /**< learning episodes ended since boot */
    uint32_t episode_cycles;   /**< Q steps in the running episode */
    float progress_sum_cm;     /**< slmic.target_auto: progress of the table's learning cycles so far */
    uint32_t progress_cycles;  /**< ... and their count */
    bool hold_course;          /**< started by fault.auto_recover: keep heading_ref, no episodes */
    uint8_t library_key;       /**< key of the library slot the last fault switch loaded, CTRL_LIBRARY_NONE */
} ctrl_fins_t;

/** Position estimate. */
typedef struct {
    float x_m, y_m;            /**< latest estimate (fix or dead reckoning) */
    uint8_t source;            /**< link_pos_source_t */
    bool have_fix;             /**< a fix with quality > 0 arrived since boot */
    uint32_t fix_rx_us;        /**< when it arrived */
    float yaw_offset_deg;      /**< fix heading - AHRS yaw, from the last fix with a heading */
} ctrl_pos_t;

/**
 * All application state. Members are private (tests may read them); the
 * caller owns the memory and passes it to every function.
 */
/** What the fin controller knows at an SLMIC decision point (a fin-cycle boundary or a fresh start). */
typedef struct {
    float yaw_err_deg;   /**< the yaw error the learner would see, deg */
    float progress_cm;   /**< progress of the cycle that just ended along the desired heading, cm (0: fresh start) */
    bool cycle_closed;   /**< a fin cycle ended here (false: a fresh start, nothing to close) */
    uint8_t state;       /**< ql_state_from_yaw(yaw_err_deg) */
    float reward;        /**< R = ql_reward(state, progress_cm) of the cycle that ended (0 on a fresh start) */
    uint8_t num_actions; /**< actions an agent may choose: 0 .. num_actions - 1 */
    float w_max_deg;     /**< the widest fin an agent may ask for (mud.w_max_deg), deg */
    float next_err_deg;  /**< the error the next cycle starts from: yaw_err_deg, unless the closed cycle ended a
                              learning episode (slmic.episodes) and the heading was re-centred, deg */
    float target_cm;     /**< the R_a target the reward was computed with (slmic.target_auto moves it), cm */
} ctrl_agent_decision_t;

/** ctrl_agent_fn's answer: let the firmware's own learner choose. */
#define CTRL_AGENT_PASS (-1)
/** ctrl_agent_fn's answer: the fin widths it wrote to w_m_deg[] (clamped to [0, w_max_deg]). */
#define CTRL_AGENT_WIDTHS (-2)

/**
 * An agent that decides SLMIC's fin cycles instead of the firmware's learner
 * (the simulator's Gymnasium environment). Called synchronously in the
 * control tick at each decision point; returns an action 0 .. num_actions - 1,
 * CTRL_AGENT_WIDTHS after writing w_m_deg[0] (fin L1) and w_m_deg[1] (L2),
 * or CTRL_AGENT_PASS. It must not call into the firmware.
 */
typedef int (*ctrl_agent_fn)(void *user, const ctrl_agent_decision_t *d, float w_m_deg[2]);

typedef struct {
    /* parameters and stores */
    params_t params;
    params_value_t pval[CTRL_PARAM_COUNT];
    store_t store[2];             /**< index hal_store_id_t */
    bool store_ok[2];
    uint32_t flags;               /**< CTRL_FLAG_* and HAL_FLAG_FLASH_ERROR */
    /* host link */
    link_decoder_t dec;
    uint8_t rx_buf[LINK_FRAME_MAX_RAW_LEN];
    uint8_t tx_buf[CTRL_TX_BUF_LEN]; /**< every link frame and every bus packet is built here */
    union {
        link_msg_t msg;                /**< the request being handled / QTABLE reply */
        uint8_t blob[CTRL_PARAM_BLOB_MAX]; /**< parameter and Q-table blobs for the stores */
    } scratch;
    uint16_t telem_seq;
    uint16_t event_seq;
    uint32_t tx_dropped;
    bool tx_broken;               /**< a frame went out partly: send a 0x00 before the next */
    bool silent;                  /**< on_silence acted; cleared by the next valid frame */
    bool have_step_seq;
    uint16_t step_seq;            /**< seq of the last TIME_STEP (retry detection) */
    uint32_t last_rx_us;          /**< time of the last valid frame */
    /* time */
    uint32_t clock_ms;            /**< firmware time, ms (ctrl_time_ms) */
    uint32_t clock_us;            /**< hal time at clock_ms */
    uint32_t boot_ms;
    uint32_t tick_due_us;
    uint32_t telem_due_us;
    uint32_t telem_last_ms;       /**< time_ms of the last TELEMETRY (each frame's is its own) */
    uint32_t last_tick_us;
    bool ticked;                  /**< a tick has run (last_tick_us valid) */
    uint32_t ticks;               /**< control ticks run */
    uint32_t overruns;
    /* attitude */
    ahrs_t ahrs;
    hal_imu_sample_t imu;         /**< last sample fused */
    bool imu_valid;
    bool imu_injected;            /**< it came from SENSOR_INJECT */
    uint32_t inject_us;           /**< hal time of the last injected sample */
    /* mode */
    uint8_t mode;                 /**< link_mode_t */
    bool armed;
    uint32_t phase_us;            /**< time into the gait cycle */
    uint32_t phase_period_us;     /**< the cycle period phase_us was counted in */
    float mode_time_s;            /**< since the mode started */
    float heading_ref_deg;        /**< desired heading, AHRS yaw: where the robot faced when the gait started */
    bool heading_wait;            /**< the mode needs a heading and stands until ctrl_heading_ready() */
    uint8_t damage_legs;          /**< DAMAGE_SET: lost legs */
    uint16_t damage_joints;       /**< DAMAGE_SET: failed joints */
    /* servos, fins, position, sequence */
    ctrl_servos_t sv;
    ctrl_fins_t fin;
    ctrl_pos_t pos;
    gait_seq_t seq;
    dxl_parser_t parser;
    uint8_t parser_buf[DXL_RX_BUFFER_SIZE(CTRL_READ_LEN)];
    dxl_sync_read_t sr;
    /* an external SLMIC agent (ctrl_set_agent) */
    ctrl_agent_fn agent_fn;
    void *agent_user;
} ctrl_t;

/* ---- lifecycle -------------------------------------------------------------- */

/**
 * Start the application on an initialised port (hal_init() already called):
 * parameters and Q-table from the stores (defaults and a CTRL_FLAG_* when a
 * store is missing or corrupt), AHRS, link decoder, servo discovery with
 * torque off, mode IDLE, disarmed, EVENT BOOT. Never fails on a bad store or
 * an empty bus. Returns CIQR_ERR_ARG for NULL, else CIQR_OK.
 */
ciqr_err_t ctrl_init(ctrl_t *c);

/**
 * Non-blocking step: handle the link bytes that arrived (answering every
 * request), fuse new IMU samples, run every task due at hal_time_us(), and
 * a deferred Q-table save once disarmed. Call it as often as possible;
 * ctrl_next_due_us() says when something is due next. NULL does nothing.
 */
void ctrl_poll(ctrl_t *c);

/**
 * hal_time_us() instant at which the next task (tick or telemetry) is due,
 * for a port that sleeps between polls; compare wrap-safe. In lockstep time
 * moves only by TIME_STEP, so a port blocks on link input instead. 0 for NULL.
 */
uint32_t ctrl_next_due_us(const ctrl_t *c);

/** The parameter table and values (read-only view for tests and tools); NULL for NULL. */
const params_t *ctrl_params(const ctrl_t *c);

/* ---- the board ports' entry points over one static ctrl_t ----------------------- */

/** ctrl_init() of the application's static instance. */
void ctrl_app_init(void);
/** ctrl_poll() of the application's static instance. */
void ctrl_app_poll(void);
/** The static instance (for a port that needs ctrl_next_due_us()). */
ctrl_t *ctrl_app(void);

/**
 * Attach an agent (@p fn non-NULL) that chooses the fin cycles in SLMIC mode
 * while armed, or detach it (NULL). While attached the firmware's learner
 * takes no step and its table is left as it is; telemetry reports the
 * agent's state, action, reward and widths. Survives nothing: ctrl_init()
 * detaches. NULL @p c does nothing.
 */
void ctrl_set_agent(ctrl_t *c, ctrl_agent_fn fn, void *user);

/* ---- pure helpers (documented decisions, unit-tested) ---------------------------- */

/**
 * Choose the mudskipper fins from @p fin_legs (leg mask, bit = leg usable as
 * a fin) by the rule in the file comment. Writes L1 to fins[0], L2 to
 * fins[1] (the same leg twice with one fin leg; both CIQR_LEG_FL with none)
 * and returns the number of distinct fin legs, 0..2. NULL @p fins returns 0.
 */
uint8_t ctrl_choose_fins(uint8_t fin_legs, ciqr_leg_t fins[2]);

/**
 * MUD fin width of @p leg (Fig. 12): w0 + s k yaw_err clamped to
 * [0, w_max], s = +1 on a left leg (FL, RL), -1 on a right leg; deg.
 * A non-finite yaw error or bad leg gives w0 clamped.
 */
float ctrl_mud_width_deg(ciqr_leg_t leg, float w0_deg, float k, float yaw_err_deg, float w_max_deg);

#endif /* CTRL_H */
