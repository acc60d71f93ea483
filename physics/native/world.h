/* The C face of physics/native/world.c; also the cdef of physics/native_build.py (keep them the same). */
#include <stdint.h>

typedef struct cpVect { double x, y; } cpVect;
typedef struct cpSpace cpSpace;
typedef struct cpBody cpBody;
typedef struct cpShape cpShape;
typedef struct cpConstraint cpConstraint;

struct fl_cp {  /* the Chipmunk functions of pymunk's shared library */
    void (*BodySetPosition)(cpBody *, cpVect);
    void (*BodySetVelocity)(cpBody *, cpVect);
    void (*BodySetAngle)(cpBody *, double);
    void (*BodySetAngularVelocity)(cpBody *, double);
    cpVect (*BodyGetPosition)(cpBody *);
    cpVect (*BodyGetVelocity)(cpBody *);
    double (*BodyGetAngle)(cpBody *);
    double (*BodyGetAngularVelocity)(cpBody *);
    void (*BodySetForce)(cpBody *, cpVect);
    cpVect (*BodyGetForce)(cpBody *);
    void (*SpaceStep)(cpSpace *, double);
    void (*SpaceRemoveShape)(cpSpace *, cpShape *);
    cpShape *(*SpaceAddShape)(cpSpace *, cpShape *);
    void (*SpaceSetShapeIDCounter)(cpSpace *, uintptr_t);
    void (*SpaceSetTimestamp)(cpSpace *, unsigned int);
    cpConstraint *(*PinJointNew)(cpBody *, cpBody *, cpVect, cpVect);
    void (*PinJointSetDist)(cpConstraint *, double);
    void (*ConstraintSetCollideBodies)(cpConstraint *, unsigned char);
    void (*ConstraintSetErrorBias)(cpConstraint *, double);
    cpConstraint *(*SpaceAddConstraint)(cpSpace *, cpConstraint *);
    void (*SpaceRemoveConstraint)(cpSpace *, cpConstraint *);
    void (*ConstraintFree)(cpConstraint *);
};

typedef struct fl_world fl_world;

void fl_set_chipmunk(const struct fl_cp *api);
double fl_hypot(double x, double y);
fl_world *fl_world_new(cpSpace *space, cpBody **bodies, cpShape **shapes, int n, const int *agents, int m,
                       const double *radii, const double *masses, int n_static_shapes, double dt,
                       int steps_per_frame, int frames_per_decision, double grab_gap, double grab_reach,
                       double error_bias, const double *dirs);
void fl_world_free(fl_world *w);
void fl_world_boundary(fl_world *w);
void fl_world_restore(fl_world *w, const double *pos, const double *vel, const double *ang, const double *angvel,
                      const int64_t *attached);
void fl_world_read(const fl_world *w, double *pos, double *vel, double *ang, double *angvel, int64_t *attached);
void fl_world_attached(const fl_world *w, int64_t *attached);
int fl_world_grab_target(fl_world *w, int k);
void fl_world_advance(fl_world *w, const int64_t *actions, const double *strengths, double *f_pos, double *f_vel,
                      double *f_ang, double *f_angvel, int64_t *f_att);
void fl_world_predict(fl_world *w, const double *pos, const double *vel, const double *ang, const double *angvel,
                      const int64_t *attached, int k, const int64_t *actions, const double *strengths, double *o_pos,
                      double *o_vel, double *o_ang, double *o_angvel, int64_t *o_att);
