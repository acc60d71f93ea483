/* The motion planner's inner loop in C: UCT search (agents/planner/mcts.py) over the compiled transition, with the
 * objective potentials (agents/planner/potentials.py) evaluated here. Every operation follows the Python reference
 * in the same order (ties broken by insertion order as Python's dicts and max() do; the uniform draws are
 * numpy's Generator.integers, Lemire's method on the generator's own bit stream), so a search returns the values
 * of the reference bit for bit (tests/agents/test_native_search.py and the table fixture check it). */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "world.h"
#include "search.h"

#define NA 12
#define NOOP 9
#define GRAB 10
#define RELEASE 11

/* -- numpy's Generator.integers(n) for 1 <= n < 2**32 (random_bounded_uint64_fill -> bounded Lemire, 32 bit) -- */

static int64_t draw_below(fl_bitgen *g, int64_t n) {
    uint32_t rng = (uint32_t)(n - 1);
    if (rng == 0) return 0;
    if (rng == 0xFFFFFFFFu) return (int64_t)g->next_uint32(g->state);
    uint32_t rng_excl = rng + 1;
    uint64_t m = (uint64_t)g->next_uint32(g->state) * rng_excl;
    uint32_t leftover = (uint32_t)(m & 0xFFFFFFFFu);
    if (leftover < rng_excl) {
        uint32_t threshold = (UINT32_MAX - rng) % rng_excl;
        while (leftover < threshold) {
            m = (uint64_t)g->next_uint32(g->state) * rng_excl;
            leftover = (uint32_t)(m & 0xFFFFFFFFu);
        }
    }
    return (int64_t)(m >> 32);
}

int64_t fl_draw_below(fl_bitgen *g, int64_t n) { return draw_below(g, n); }

/* -- potentials ---------------------------------------------------------------------------------------------- */

static inline double py_max(double a, double b) { return b > a ? b : a; } /* max(a, b) */
static inline double py_min(double a, double b) { return b < a ? b : a; } /* min(a, b) */
static inline double dist(const double *p, const double *q) { return fl_hypot(p[0] - q[0], p[1] - q[1]); }

static double sample_point(const fl_geo *geo, const double *field, double x, double y) {
    double h = geo->h;
    double gx = py_min(py_max(x / h - 0.5, 0.0), (double)(geo->nx - 1) - 1e-9);
    double gy = py_min(py_max(y / h - 0.5, 0.0), (double)(geo->ny - 1) - 1e-9);
    long j0 = (long)gx, i0 = (long)gy;
    if (j0 > geo->nx - 2) j0 = geo->nx - 2;
    if (i0 > geo->ny - 2) i0 = geo->ny - 2;
    double wx = gx - (double)j0, wy = gy - (double)i0;
    const double *row0 = field + i0 * geo->nx, *row1 = field + (i0 + 1) * geo->nx;
    return (row0[j0] * (1 - wx) + row0[j0 + 1] * wx) * (1 - wy) + (row1[j0] * (1 - wx) + row1[j0 + 1] * wx) * wy;
}

static double gap(const fl_pot *p, int a, int b, const double *pos) {
    int k = p->field_entity[0] == b ? 0 : 1;
    const double *pa = pos + 2 * a, *pb = pos + 2 * b;
    double d = sample_point(p->geo, p->field[k], pa[0], pa[1]) - p->bias[k];
    double shift = dist(pa, pb) - dist(pa, p->origin[k]);
    d = py_max(d + shift, dist(pa, pb));
    return py_max(0.0, d - p->geo->radii[a] - p->geo->radii[b]);
}

double fl_potential(const fl_pot *p, const double *pos, const int64_t *attached) {
    const fl_geo *geo = p->geo;
    if (p->hinder) {
        double cost = py_min(-fl_potential(p->owner, pos, attached), geo->hinder_cap);
        const double *q = pos + 2 * p->actor;
        double d = py_max(sample_point(geo, p->key_field, q[0], q[1]) - p->key_bias, 0.0);
        double key[2];
        const double *kp = pos + 2 * p->key;
        if (p->block_kind == 0) {
            key[0] = kp[0]; key[1] = kp[1];
        } else {
            const double *dest = p->block_kind == 2 ? pos + 2 * p->block_entity : p->block_point;
            key[0] = 0.5 * (kp[0] + dest[0]);
            key[1] = 0.5 * (kp[1] + dest[1]);
        }
        d += dist(q, key) - dist(q, p->key_origin);
        return cost - geo->hinder_pull * py_max(0.0, d - p->reach);
    }
    int i = p->actor, x = p->mover;
    int64_t held = attached[p->actor_slot];
    if (p->kind == 2) {
        const double *pa = pos + 2 * p->goal_entity, *pb = pos + 2 * p->goal_target;
        double g = dist(pa, pb) - geo->radii[p->goal_entity] - geo->radii[p->goal_target];
        return -(py_max(0.0, geo->avoid_gap - g) + (held == -1 ? 0.0 : geo->release_cost));
    }
    int achieved;
    if (p->kind == 0) {
        const double *e = pos + 2 * p->goal_entity;
        achieved = p->lm_lower[0] <= e[0] && e[0] <= p->lm_upper[0] && p->lm_lower[1] <= e[1] && e[1] <= p->lm_upper[1];
    } else {
        const double *pa = pos + 2 * p->goal_entity, *pb = pos + 2 * p->goal_target;
        double g = dist(pa, pb) - (geo->radii[p->goal_entity] + geo->radii[p->goal_target]);
        achieved = g <= geo->touch_gap;
    }
    if (achieved) return held == -1 ? 0.0 : -geo->release_cost;
    double cost = 0.0;
    if (x != i) {
        if (held != x) {
            if (held != -1) cost += geo->release_cost;
            cost += gap(p, i, x, pos) + geo->grab_cost;
        }
        cost += geo->release_cost;
    } else if (held != -1) {
        cost += geo->release_cost;
    }
    double factor = x != i ? geo->drag_factor : 1.0;
    if (p->dest_landmark >= 0) {
        const double *e = pos + 2 * x;
        cost += factor * sample_point(geo, p->dest_field, e[0], e[1]);
    } else if (p->dest_entity >= 0) {
        cost += p->dest_has_field ? factor * gap(p, x, p->dest_entity, pos) : 0.0;
    }
    return -cost;
}

/* fl_potential of each of n potentials at one state (one call from Python for a list of them) */
void fl_potentials(fl_pot **pots, int n, const double *pos, const int64_t *attached, double *out) {
    for (int k = 0; k < n; k++) out[k] = fl_potential(pots[k], pos, attached);
}

/* -- the physics tree: decision steps from one root, shared by every objective's search (TransitionCache) ---- */

typedef struct {
    int state;            /* offset of the state in the pool (pos, vel, ang, angvel: 6n doubles; attached: m) */
    int child[NA];        /* physics node after each action, or -1 */
    int n_actions;        /* distinct actions there (0 at the depth limit) */
    int8_t actions[NA];
} pnode;

struct fl_ptree {
    fl_world *world;
    int slot, n, m, depth;
    double strength;
    int64_t other_actions[16];
    double strengths[16];
    pnode *nodes;
    int n_nodes, cap_nodes;
    double *states;       /* 6n doubles per node */
    int64_t *held;        /* m per node */
    int simulated;
};

static int grow(void **buf, int *cap, int need, size_t size) {
    if (need <= *cap) return 1;
    int c = *cap ? *cap : 64;
    while (c < need) c *= 2;
    void *p = realloc(*buf, (size_t)c * size);
    if (!p) return 0;
    *buf = p;
    *cap = c;
    return 1;
}

static int add_pnode(fl_ptree *t) {
    int cap = t->cap_nodes;
    if (!grow((void **)&t->nodes, &t->cap_nodes, t->n_nodes + 1, sizeof(pnode))) return -1;
    if (t->cap_nodes != cap) {
        double *s = realloc(t->states, (size_t)t->cap_nodes * 6 * t->n * sizeof(double));
        int64_t *h = realloc(t->held, (size_t)t->cap_nodes * (t->m ? t->m : 1) * sizeof(int64_t));
        if (!s || !h) return -1;
        t->states = s;
        t->held = h;
    }
    int k = t->n_nodes++;
    for (int a = 0; a < NA; a++) t->nodes[k].child[a] = -1;
    t->nodes[k].n_actions = 0;
    return k;
}

static double *node_state(fl_ptree *t, int k) { return t->states + (size_t)k * 6 * t->n; }
static int64_t *node_held(fl_ptree *t, int k) { return t->held + (size_t)k * (t->m ? t->m : 1); }

static void read_state(fl_ptree *t, int k) {
    double *s = node_state(t, k);
    int n = t->n;
    fl_world_read(t->world, s, s + 2 * n, s + 4 * n, s + 5 * n, node_held(t, k));
}

static void restore_node(fl_ptree *t, int k) {
    double *s = node_state(t, k);
    int n = t->n;
    fl_world_restore(t->world, s, s + 2 * n, s + 4 * n, s + 5 * n, node_held(t, k));
}

/* distinct_actions(): 0..9, GRAB if it would grab something, RELEASE if something is held */
static int distinct(fl_ptree *t, int8_t *out, int *rep_grab, int *rep_release) {
    int64_t att[16];
    fl_world_attached(t->world, att);
    int held = att[t->slot] != -1;
    int can_grab = !held && fl_world_grab_target(t->world, t->slot) != -1;
    int k = 0;
    for (int a = 0; a < 10; a++) out[k++] = (int8_t)a;
    if (can_grab) out[k++] = GRAB;
    if (held) out[k++] = RELEASE;
    if (rep_grab) *rep_grab = can_grab ? GRAB : NOOP;
    if (rep_release) *rep_release = held ? RELEASE : NOOP;
    return k;
}

fl_ptree *fl_ptree_new(fl_world *world, int slot, double strength, const int64_t *other_actions, int m, int n,
                       int depth, const double *pos, const double *vel, const double *ang, const double *angvel,
                       const int64_t *attached) {
    fl_ptree *t = calloc(1, sizeof(fl_ptree));
    if (!t) return NULL;
    t->world = world;
    t->slot = slot;
    t->n = n;
    t->m = m;
    t->depth = depth;
    t->strength = strength;
    for (int k = 0; k < m && k < 16; k++) {
        t->other_actions[k] = other_actions[k];
        t->strengths[k] = 1.0;
    }
    t->strengths[slot] = strength;
    int root = add_pnode(t);
    if (root < 0) { fl_ptree_free(t); return NULL; }
    double *s = node_state(t, root);
    memcpy(s, pos, sizeof(double) * 2 * n);
    memcpy(s + 2 * n, vel, sizeof(double) * 2 * n);
    memcpy(s + 4 * n, ang, sizeof(double) * n);
    memcpy(s + 5 * n, angvel, sizeof(double) * n);
    memcpy(node_held(t, root), attached, sizeof(int64_t) * m);
    return t;
}

void fl_ptree_free(fl_ptree *t) {
    if (!t) return;
    free(t->nodes);
    free(t->states);
    free(t->held);
    free(t);
}

int fl_ptree_simulated(const fl_ptree *t) { return t->simulated; }

/* the child of physics node k after action a, simulated on first use */
static int step_node(fl_ptree *t, int k, int a, int depth) {
    int c = t->nodes[k].child[a];
    if (c >= 0) return c;
    restore_node(t, k);
    int64_t acts[16];
    for (int j = 0; j < t->m && j < 16; j++) acts[j] = t->other_actions[j];
    acts[t->slot] = a;
    fl_world_advance(t->world, acts, t->strengths, NULL, NULL, NULL, NULL, NULL);
    c = add_pnode(t);
    if (c < 0) return -1;
    read_state(t, c);
    t->nodes[c].n_actions = depth + 1 >= t->depth ? 0 : distinct(t, t->nodes[c].actions, NULL, NULL);
    t->nodes[k].child[a] = c;
    t->simulated++;
    return c;
}

/* -- the search ------------------------------------------------------------------------------------------------ */

typedef struct {
    int pnode, depth, n, n_children, n_untried, last_action;
    double phi, value, reward;
    int8_t untried[NA];
    int8_t order[NA];      /* actions of the children, in the order they were expanded */
    int child[NA];         /* search node of each action, or -1 */
    double score[NA];      /* reward + discount * value of each expanded child */
} snode;

int fl_search(fl_ptree *t, const fl_pot *pot, fl_bitgen *rng, int simulations, double discount, double exploration,
              double *q_out, int64_t *visits_out, double *best_pos, double *best_vel, double *best_ang,
              double *best_angvel, int64_t *best_held, int *depth_out, int *transitions_out) {
    int cap = simulations + 2;
    snode *nodes = malloc(sizeof(snode) * (size_t)cap);
    int *path = malloc(sizeof(int) * (size_t)(t->depth + 2));
    if (!nodes || !path) { free(nodes); free(path); return -1; }
    int n_nodes = 0, transitions = 0;
    int n = t->n;

    /* the root: its state, distinct actions, and the representative of every action */
    restore_node(t, 0);
    int rep_grab, rep_release;
    int8_t root_actions[NA];
    int n_root = distinct(t, root_actions, &rep_grab, &rep_release);
    snode *root = &nodes[n_nodes++];
    memset(root, 0, sizeof(snode));
    root->pnode = 0;
    root->phi = fl_potential(pot, node_state(t, 0), node_held(t, 0));
    root->n_untried = n_root;
    memcpy(root->untried, root_actions, NA);
    for (int a = 0; a < NA; a++) root->child[a] = -1;
    root->last_action = -1;

    for (int sim = 0; sim < simulations; sim++) {
        int node = 0, len = 0;
        path[len++] = 0;
        while (nodes[node].n_untried == 0 && nodes[node].n_children) {
            snode *nd = &nodes[node];
            double log_n = log((double)(nd->n + 1));
            int best = -1;
            double best_score = -INFINITY;
            for (int c = 0; c < nd->n_children; c++) {
                int a = nd->order[c];
                int ch = nd->child[a];
                double score = nd->score[a] + exploration * sqrt(log_n / (double)(nodes[ch].n + 1));
                if (score > best_score) { best = ch; best_score = score; }
            }
            if (best < 0) break;
            node = best;
            path[len++] = node;
        }
        if (nodes[node].n_untried) {
            snode *nd = &nodes[node];
            int idx = (int)draw_below(rng, nd->n_untried);
            int a = nd->untried[idx];
            memmove(nd->untried + idx, nd->untried + idx + 1, (size_t)(nd->n_untried - idx - 1));
            nd->n_untried--;
            int pc = step_node(t, nd->pnode, a, nd->depth);
            if (pc < 0) { free(nodes); free(path); return -1; }
            transitions++;
            double phi = fl_potential(pot, node_state(t, pc), node_held(t, pc));
            int c = n_nodes++;
            snode *ch = &nodes[c];
            nd = &nodes[node];
            memset(ch, 0, sizeof(snode));
            ch->pnode = pc;
            ch->phi = phi;
            ch->depth = nd->depth + 1;
            ch->reward = phi - nd->phi - pot->geo->action_costs[a];
            ch->n_untried = t->nodes[pc].n_actions;
            memcpy(ch->untried, t->nodes[pc].actions, NA);
            for (int b = 0; b < NA; b++) ch->child[b] = -1;
            ch->last_action = a;
            ch->value = 0.0;
            nd->child[a] = c;
            nd->order[nd->n_children++] = (int8_t)a;
            path[len++] = c;
        }
        for (int k = len - 1; k >= 0; k--) {
            snode *nd = &nodes[path[k]];
            nd->n += 1;
            if (nd->n_children) {
                double v = nd->score[(int)nd->order[0]];
                for (int c = 1; c < nd->n_children; c++) {
                    double s = nd->score[(int)nd->order[c]];
                    if (s > v) v = s;
                }
                nd->value = v;
            }
            if (k) nodes[path[k - 1]].score[nd->last_action] = nd->reward + discount * nd->value;
        }
    }
    for (int a = 0; a < NA; a++) { q_out[a] = -INFINITY; visits_out[a] = 0; }
    for (int c = 0; c < root->n_children; c++) {
        int a = root->order[c];
        snode *ch = &nodes[root->child[a]];
        q_out[a] = ch->reward + discount * ch->value;
        visits_out[a] = ch->n;
    }
    double q_noop = q_out[NOOP];
    int64_t v_noop = visits_out[NOOP];
    if (rep_grab == NOOP) { q_out[GRAB] = q_noop; visits_out[GRAB] = v_noop; }
    if (rep_release == NOOP) { q_out[RELEASE] = q_noop; visits_out[RELEASE] = v_noop; }
    /* the principal variation */
    int node = 0, depth = 0;
    while (nodes[node].n_children) {
        snode *nd = &nodes[node];
        int best = nd->child[(int)nd->order[0]];
        double best_v = nodes[best].reward + discount * nodes[best].value;
        for (int c = 1; c < nd->n_children; c++) {
            int ch = nd->child[(int)nd->order[c]];
            double v = nodes[ch].reward + discount * nodes[ch].value;
            if (v > best_v) { best = ch; best_v = v; }
        }
        node = best;
        depth++;
    }
    const double *s = node_state(t, nodes[node].pnode);
    memcpy(best_pos, s, sizeof(double) * 2 * n);
    memcpy(best_vel, s + 2 * n, sizeof(double) * 2 * n);
    memcpy(best_ang, s + 4 * n, sizeof(double) * n);
    memcpy(best_angvel, s + 5 * n, sizeof(double) * n);
    memcpy(best_held, node_held(t, nodes[node].pnode), sizeof(int64_t) * t->m);
    *depth_out = depth;
    *transitions_out = transitions;
    free(nodes);
    free(path);
    return 0;
}
