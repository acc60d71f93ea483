/* The C face of physics/native/search.c (part of the cdef of physics/native_build.py: keep them the same). */

typedef struct fl_bitgen {  /* numpy's bitgen_t (numpy/random/bitgen.h) */
    void *state;
    uint64_t (*next_uint64)(void *st);
    uint32_t (*next_uint32)(void *st);
    double (*next_double)(void *st);
    uint64_t (*next_raw)(void *st);
} fl_bitgen;

typedef struct fl_geo {  /* a scene's distance grid, radii and the planner's constants (potentials.py, goals.py) */
    int nx, ny;
    double h;
    const double *radii;
    double hinder_cap, hinder_pull, avoid_gap, release_cost, grab_cost, drag_factor, touch_gap;
    double action_costs[12];
} fl_geo;

typedef struct fl_pot {  /* one potentials.Potential */
    const fl_geo *geo;
    int hinder;
    /* a goal's own potential */
    int kind;            /* 0 on, 1 touch, 2 avoid */
    int actor, actor_slot, mover, dest_landmark, dest_entity, dest_has_field;
    int goal_entity, goal_target;
    double lm_lower[2], lm_upper[2];
    int field_entity[2];
    const double *field[2];
    double bias[2];
    double origin[2][2];
    const double *dest_field;
    /* a hindering objective */
    const struct fl_pot *owner;
    int key, block_kind, block_entity;  /* block_kind: 0 the key entity itself, 1 a point, 2 an entity */
    double block_point[2];
    const double *key_field;
    double key_bias;
    double key_origin[2];
    double reach;
} fl_pot;

typedef struct fl_ptree fl_ptree;

int64_t fl_draw_below(fl_bitgen *g, int64_t n);
double fl_potential(const fl_pot *p, const double *pos, const int64_t *attached);
void fl_potentials(fl_pot **pots, int n, const double *pos, const int64_t *attached, double *out);
fl_ptree *fl_ptree_new(fl_world *world, int slot, double strength, const int64_t *other_actions, int m, int n,
                       int depth, const double *pos, const double *vel, const double *ang, const double *angvel,
                       const int64_t *attached);
void fl_ptree_free(fl_ptree *t);
int fl_ptree_simulated(const fl_ptree *t);
int fl_search(fl_ptree *t, const fl_pot *pot, fl_bitgen *rng, int simulations, double discount, double exploration,
              double *q_out, int64_t *visits_out, double *best_pos, double *best_vel, double *best_ang,
              double *best_angvel, int64_t *best_held, int *depth_out, int *transitions_out);
