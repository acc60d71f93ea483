/* The Flatland transition in C: restore a state, take the decision boundary, hold the agents' actions for one
 * decision step, read the state back, all against the Chipmunk functions of pymunk's own shared library (their
 * addresses are handed over once by physics/native.py), so the dynamics are pymunk's, bit for bit.
 *
 * It does exactly what physics/world.py's ReferenceSimulator does, in the same order of floating-point operations
 * (compiled with -ffp-contract=off: no fused multiply-adds the Python code does not make); the one non-trivial
 * function it needs from Python, math.hypot, is reproduced by fl_hypot below. */

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "world.h"

static struct fl_cp CP;
static int CP_READY = 0;

void fl_set_chipmunk(const struct fl_cp *api) {
    CP = *api;
    CP_READY = 1;
}

/* -- math.hypot of CPython 3.12 (Modules/mathmodule.c, vector_norm for two coordinates): a compensated sum of
 * the scaled squares with one differential correction, so the result is what Python's math.hypot returns. */

typedef struct { double hi, lo; } fl_dd;

static inline fl_dd fl_fast_sum(double a, double b) {
    double x = a + b;
    double y = (a - x) + b;
    fl_dd r = {x, y};
    return r;
}

static inline fl_dd fl_mul(double x, double y) {
    double z = x * y;
    double zz = fma(x, y, -z);
    fl_dd r = {z, zz};
    return r;
}

static double fl_norm(int n, double *vec, double max, int found_nan) {
    double x, h, scale, csum = 1.0, frac1 = 0.0, frac2 = 0.0;
    fl_dd pr, sm;
    int max_e, i;
    if (isinf(max)) return max;
    if (found_nan) return NAN;
    if (max == 0.0 || n <= 1) return max;
    frexp(max, &max_e);
    if (max_e < -1023) {
        for (i = 0; i < n; i++) vec[i] /= DBL_MIN;
        return DBL_MIN * fl_norm(n, vec, max / DBL_MIN, found_nan);
    }
    scale = ldexp(1.0, -max_e);
    for (i = 0; i < n; i++) {
        x = vec[i] * scale;
        pr = fl_mul(x, x);
        sm = fl_fast_sum(csum, pr.hi);
        csum = sm.hi;
        frac1 += pr.lo;
        frac2 += sm.lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2));
    pr = fl_mul(-h, h);
    sm = fl_fast_sum(csum, pr.hi);
    csum = sm.hi;
    frac1 += pr.lo;
    frac2 += sm.lo;
    x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}

double fl_hypot(double x, double y) {
    double v[2] = {fabs(x), fabs(y)}, max = 0.0;
    int nan = 0;
    for (int i = 0; i < 2; i++) { /* math_hypot's loop: NaN never becomes the maximum */
        nan |= isnan(v[i]);
        if (v[i] > max) max = v[i];
    }
    return fl_norm(2, v, max, nan);
}

/* -- the world --------------------------------------------------------------------------------------------- */

struct fl_world {
    cpSpace *space;
    int n, m, n_static_shapes, steps_per_decision, steps_per_frame;
    cpBody **bodies;
    cpShape **shapes;
    int *agents;              /* (m) entity index of each agent */
    double *radii, *masses;   /* (n) */
    cpConstraint **joints;    /* (m) the grab joint of each agent, or NULL */
    int64_t *attached;        /* (m) entity held by each agent, or -1 */
    double dt, grab_gap, grab_reach, error_bias;
    double dirs[8][2];
    int fresh;                /* a decision boundary was just taken and nothing has moved since */
    /* scratch of advance */
    double *push;             /* (n, 2) */
    char *pushed;             /* (n) */
    double *gaps;             /* (n) */
};

fl_world *fl_world_new(cpSpace *space, cpBody **bodies, cpShape **shapes, int n, const int *agents, int m,
                       const double *radii, const double *masses, int n_static_shapes, double dt,
                       int steps_per_frame, int frames_per_decision, double grab_gap, double grab_reach,
                       double error_bias, const double *dirs) {
    if (!CP_READY) return NULL;
    fl_world *w = calloc(1, sizeof(fl_world));
    if (!w) return NULL;
    w->space = space;
    w->n = n;
    w->m = m;
    w->n_static_shapes = n_static_shapes;
    w->steps_per_frame = steps_per_frame;
    w->steps_per_decision = steps_per_frame * frames_per_decision;
    w->bodies = malloc(sizeof(cpBody *) * n);
    w->shapes = malloc(sizeof(cpShape *) * n);
    w->agents = malloc(sizeof(int) * (m ? m : 1));
    w->radii = malloc(sizeof(double) * n);
    w->masses = malloc(sizeof(double) * n);
    w->joints = calloc(m ? m : 1, sizeof(cpConstraint *));
    w->attached = malloc(sizeof(int64_t) * (m ? m : 1));
    w->push = malloc(sizeof(double) * 2 * n);
    w->pushed = malloc(n);
    w->gaps = malloc(sizeof(double) * n);
    if (!w->bodies || !w->shapes || !w->agents || !w->radii || !w->masses || !w->joints || !w->attached || !w->push
        || !w->pushed || !w->gaps) {
        fl_world_free(w);
        return NULL;
    }
    memcpy(w->bodies, bodies, sizeof(cpBody *) * n);
    memcpy(w->shapes, shapes, sizeof(cpShape *) * n);
    memcpy(w->agents, agents, sizeof(int) * m);
    memcpy(w->radii, radii, sizeof(double) * n);
    memcpy(w->masses, masses, sizeof(double) * n);
    for (int k = 0; k < m; k++) w->attached[k] = -1;
    w->dt = dt;
    w->grab_gap = grab_gap;
    w->grab_reach = grab_reach;
    w->error_bias = error_bias;
    memcpy(w->dirs, dirs, sizeof(double) * 16);
    w->fresh = 0;
    return w;
}

static void remove_joint(fl_world *w, int k) {
    if (w->joints[k]) {
        CP.SpaceRemoveConstraint(w->space, w->joints[k]);
        CP.ConstraintFree(w->joints[k]);
        w->joints[k] = NULL;
    }
}

void fl_world_free(fl_world *w) {
    if (!w) return;
    if (w->joints && CP_READY)
        for (int k = 0; k < w->m; k++) remove_joint(w, k);
    free(w->bodies); free(w->shapes); free(w->agents); free(w->radii); free(w->masses); free(w->joints);
    free(w->attached); free(w->push); free(w->pushed); free(w->gaps);
    free(w);
}

static void attach(fl_world *w, int k, int target) {
    int i = w->agents[k];
    cpVect zero = {0.0, 0.0};
    cpConstraint *joint = CP.PinJointNew(w->bodies[i], w->bodies[target], zero, zero);
    CP.PinJointSetDist(joint, w->radii[i] + w->radii[target] + w->grab_gap);
    CP.ConstraintSetCollideBodies(joint, 1);
    CP.ConstraintSetErrorBias(joint, w->error_bias);
    CP.SpaceAddConstraint(w->space, joint);
    w->joints[k] = joint;
    w->attached[k] = target;
}

/* Decision boundary: drop the contact cache and the joints' impulses; rebuild the joints from attached. */
static void boundary(fl_world *w) {
    for (int k = 0; k < w->m; k++) remove_joint(w, k);
    for (int e = 0; e < w->n; e++) CP.SpaceRemoveShape(w->space, w->shapes[e]);
    CP.SpaceSetShapeIDCounter(w->space, (uintptr_t)w->n_static_shapes);
    CP.SpaceSetTimestamp(w->space, 0);
    for (int e = 0; e < w->n; e++) CP.SpaceAddShape(w->space, w->shapes[e]);
    for (int k = 0; k < w->m; k++)
        if (w->attached[k] != -1) attach(w, k, (int)w->attached[k]);
    w->fresh = 1;
}

void fl_world_boundary(fl_world *w) { boundary(w); }

void fl_world_restore(fl_world *w, const double *pos, const double *vel, const double *ang, const double *angvel,
                      const int64_t *attached) {
    for (int e = 0; e < w->n; e++) {
        cpVect p = {pos[2 * e], pos[2 * e + 1]}, v = {vel[2 * e], vel[2 * e + 1]};
        CP.BodySetPosition(w->bodies[e], p);
        CP.BodySetVelocity(w->bodies[e], v);
        CP.BodySetAngle(w->bodies[e], ang[e]);
        CP.BodySetAngularVelocity(w->bodies[e], angvel[e]);
    }
    memcpy(w->attached, attached, sizeof(int64_t) * w->m);
    boundary(w);
}

void fl_world_read(const fl_world *w, double *pos, double *vel, double *ang, double *angvel, int64_t *attached) {
    for (int e = 0; e < w->n; e++) {
        cpVect p = CP.BodyGetPosition(w->bodies[e]), v = CP.BodyGetVelocity(w->bodies[e]);
        if (pos) { pos[2 * e] = p.x; pos[2 * e + 1] = p.y; }
        if (vel) { vel[2 * e] = v.x; vel[2 * e + 1] = v.y; }
        if (ang) ang[e] = CP.BodyGetAngle(w->bodies[e]);
        if (angvel) angvel[e] = CP.BodyGetAngularVelocity(w->bodies[e]);
    }
    if (attached) memcpy(attached, w->attached, sizeof(int64_t) * w->m);
}

void fl_world_attached(const fl_world *w, int64_t *attached) { memcpy(attached, w->attached, sizeof(int64_t) * w->m); }

/* The entity agent k would grab now (nearest surface within reach), or -1: numpy's
 * norm(pos - pos[i], axis=1) - radii - radii[i], argmin, <= grab_reach. */
int fl_world_grab_target(fl_world *w, int k) {
    int i = w->agents[k];
    cpVect pi = CP.BodyGetPosition(w->bodies[i]);
    int best = -1;
    double best_gap = INFINITY;
    for (int e = 0; e < w->n; e++) {
        double gap;
        if (e == i) {
            gap = INFINITY;
        } else {
            cpVect pe = CP.BodyGetPosition(w->bodies[e]);
            double dx = pe.x - pi.x, dy = pe.y - pi.y;
            gap = sqrt(dx * dx + dy * dy) - w->radii[e] - w->radii[i];
        }
        if (best == -1 || gap < best_gap) { best = e; best_gap = gap; }
    }
    return best_gap <= w->grab_reach ? best : -1;
}

/* Hold each agent's action for one decision step. actions (m) in 0..11 (checked by the caller), strengths (m).
 * If frames is non-NULL, record every steps_per_frame steps: positions (F, n, 2), velocities (F, n, 2),
 * angles (F, n), angular velocities (F, n), attached (F, m) with F = frames_per_decision. */
void fl_world_advance(fl_world *w, const int64_t *actions, const double *strengths, double *f_pos, double *f_vel,
                      double *f_ang, double *f_angvel, int64_t *f_att) {
    int n = w->n, m = w->m;
    if (!w->fresh) boundary(w);
    w->fresh = 0;
    /* forces of the moves; STOP brakes; GRAB and RELEASE act now (in agent order, as the Python loop) */
    double force[16][2];
    int has_force[16];
    int brake_agent[16];
    double brake_f[16];
    int n_brakes = 0;
    for (int k = 0; k < m && k < 16; k++) {
        int a = (int)actions[k];
        double f = strengths[k];
        has_force[k] = 0;
        if (a < 8) {
            force[k][0] = f * w->dirs[a][0];
            force[k][1] = f * w->dirs[a][1];
            has_force[k] = 1;
            continue;
        }
        if (a == 8) { /* STOP */
            brake_agent[n_brakes] = k;
            brake_f[n_brakes] = f;
            n_brakes++;
        } else if (a == 10 && w->attached[k] == -1) { /* GRAB */
            int target = fl_world_grab_target(w, k);
            if (target != -1) attach(w, k, target);
        } else if (a == 11 && w->joints[k] != NULL) { /* RELEASE */
            CP.SpaceRemoveConstraint(w->space, w->joints[k]);
            CP.ConstraintFree(w->joints[k]);
            w->joints[k] = NULL;
            w->attached[k] = -1;
        }
    }
    /* the push shared in proportion to mass between an agent and what it holds */
    memset(w->pushed, 0, n);
    for (int e = 0; e < n; e++) { w->push[2 * e] = 0.0; w->push[2 * e + 1] = 0.0; }
    int order[64], n_order = 0; /* bodies in the order the Python dict first met them (for the record) */
    for (int k = 0; k < m && k < 16; k++) {
        if (!has_force[k]) continue;
        int i = w->agents[k];
        int held = (int)w->attached[k];
        int ents[2];
        double shares[2];
        int count;
        if (held == -1) {
            ents[0] = i; shares[0] = 1.0; count = 1;
        } else {
            double total = w->masses[i] + w->masses[held];
            ents[0] = i; shares[0] = w->masses[i] / total;
            ents[1] = held; shares[1] = w->masses[held] / total;
            count = 2;
        }
        for (int c = 0; c < count; c++) {
            int e = ents[c];
            if (!w->pushed[e]) { w->pushed[e] = 1; if (n_order < 64) order[n_order++] = e; }
            w->push[2 * e] += force[k][0] * shares[c];
            w->push[2 * e + 1] += force[k][1] * shares[c];
        }
    }
    int br_body[32];
    double br_f[32], br_mass[32];
    int n_br = 0;
    for (int b = 0; b < n_brakes; b++) {
        int k = brake_agent[b];
        int i = w->agents[k];
        int held = (int)w->attached[k];
        double f = brake_f[b];
        if (held == -1) {
            br_body[n_br] = i; br_f[n_br] = f * 1.0; br_mass[n_br] = w->masses[i]; n_br++;
        } else {
            double total = w->masses[i] + w->masses[held];
            br_body[n_br] = i; br_f[n_br] = f * (w->masses[i] / total); br_mass[n_br] = w->masses[i]; n_br++;
            br_body[n_br] = held; br_f[n_br] = f * (w->masses[held] / total); br_mass[n_br] = w->masses[held]; n_br++;
        }
    }
    double dt = w->dt;
    int frame = 0;
    for (int s = 0; s < w->steps_per_decision; s++) {
        for (int c = 0; c < n_order; c++) {
            int e = order[c];
            cpVect fv = {w->push[2 * e], w->push[2 * e + 1]};
            CP.BodySetForce(w->bodies[e], fv);
        }
        for (int b = 0; b < n_br; b++) {
            cpBody *body = w->bodies[br_body[b]];
            cpVect v = CP.BodyGetVelocity(body);
            double vx = v.x, vy = v.y;
            double speed = fl_hypot(vx, vy);
            if (speed > 0.0) {
                double cap = br_mass[b] * speed / dt;
                double mag = (br_f[b] <= cap ? br_f[b] : cap) / speed;
                cpVect old = CP.BodyGetForce(body);
                cpVect fv = {old.x - mag * vx, old.y - mag * vy};
                CP.BodySetForce(body, fv);
            }
        }
        CP.SpaceStep(w->space, dt);
        if (f_pos && (s + 1) % w->steps_per_frame == 0) {
            fl_world_read(w, f_pos + (size_t)frame * n * 2, f_vel + (size_t)frame * n * 2, f_ang + (size_t)frame * n,
                          f_angvel + (size_t)frame * n, f_att + (size_t)frame * m);
            frame++;
        }
    }
}

/* One decision step from the same state for each of k action/strength combinations (the inverse planner's
 * physics predictions): for c in 0..k-1, restore the state, advance actions[c*m..] with strengths[c*m..], read the
 * result into row c of the outputs ((k, n, 2), (k, n, 2), (k, n), (k, n), (k, m)). */
void fl_world_predict(fl_world *w, const double *pos, const double *vel, const double *ang, const double *angvel,
                      const int64_t *attached, int k, const int64_t *actions, const double *strengths, double *o_pos,
                      double *o_vel, double *o_ang, double *o_angvel, int64_t *o_att) {
    int n = w->n, m = w->m;
    for (int c = 0; c < k; c++) {
        fl_world_restore(w, pos, vel, ang, angvel, attached);
        fl_world_advance(w, actions + (size_t)c * m, strengths + (size_t)c * m, NULL, NULL, NULL, NULL, NULL);
        fl_world_read(w, o_pos + (size_t)c * n * 2, o_vel + (size_t)c * n * 2, o_ang + (size_t)c * n,
                      o_angvel + (size_t)c * n, o_att + (size_t)c * m);
    }
}
