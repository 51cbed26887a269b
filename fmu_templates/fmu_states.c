/*
 * FMU states, which the master only ever sees wrapped (SavedState): a state pointer that this
 * loader did not hand out, or has freed, is refused without being dereferenced; an existing
 * state given to fmi2GetFMUstate is updated in place; a serialized state's header
 * (rom2fmu_protocol.h) is checked before the bytes reach the slave.
 */
#include <stdlib.h>
#include <string.h>

#include "fmu_loader.h"

#define STATE_MAGIC 0x726f6d3273746174ull /* "rom2stat" */

typedef struct SavedState_ {
    uint64_t magic;
    Instance *owner;        /* freed with it */
    fmi2FMUstate inner;     /* pythonfmu's (the slave's state object) */
    struct SavedState_ *next;
} SavedState;

static SavedState *saved_states;  /* every live state of this FMU, under states_lock */
static pthread_mutex_t states_lock = PTHREAD_MUTEX_INITIALIZER;


/* The live state behind a pointer the master gives (compared, never dereferenced first), or NULL. */
static SavedState *find_state(fmi2FMUstate state)
{
    SavedState *p;
    pthread_mutex_lock(&states_lock);
    for (p = saved_states; p != NULL && (void *)p != state; p = p->next) {}
    pthread_mutex_unlock(&states_lock);
    return p;
}

static SavedState *known_state(Instance *in, const char *function, fmi2FMUstate state)
{
    SavedState *s = state != NULL ? find_state(state) : NULL;
    if (s == NULL)
        loader_log(in, fmi2Error, "%s: %s", function, state == NULL ? "no state given (NULL)"
                   : "not a state of this FMU (another FMU's, or freed): refused");
    return s;
}

static void drop_state(Instance *in, SavedState *s)
{
    pthread_mutex_lock(&states_lock);
    for (SavedState **p = &saved_states; *p; p = &(*p)->next)
        if (*p == s) {
            *p = s->next;
            break;
        }
    pthread_mutex_unlock(&states_lock);
    real.FreeFMUstate(in->inner, &s->inner);
    s->magic = 0;
    free(s);
}

void free_states_of(Instance *in)
{
    for (;;) {
        SavedState *s;
        pthread_mutex_lock(&states_lock);
        for (s = saved_states; s != NULL && s->owner != in; s = s->next) {}
        pthread_mutex_unlock(&states_lock);
        if (s == NULL) return;
        drop_state(in, s);
    }
}

/* Wrap a new inner state into *state: in place when *state is one of ours (no leak), else new. */
static fmi2Status hand_out(Instance *in, const char *function, fmi2FMUstate inner, fmi2FMUstate *state,
                           fmi2Status status)
{
    SavedState *s = *state != NULL ? known_state(in, function, *state) : NULL;
    if (*state != NULL && s == NULL) {
        real.FreeFMUstate(in->inner, &inner);
        return fmi2Error;
    }
    if (s != NULL) {
        fmi2FMUstate old = s->inner;
        s->inner = inner;
        real.FreeFMUstate(in->inner, &old);
        return status;
    }
    if ((s = (SavedState *)calloc(1, sizeof *s)) == NULL) {
        real.FreeFMUstate(in->inner, &inner);
        loader_log(in, fmi2Error, "%s: out of memory", function);
        return fmi2Error;
    }
    s->magic = STATE_MAGIC;
    s->owner = in;
    s->inner = inner;
    pthread_mutex_lock(&states_lock);
    s->next = saved_states;
    saved_states = s;
    pthread_mutex_unlock(&states_lock);
    *state = s;
    return status;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *in = instance_of(c);
    fmi2FMUstate inner = NULL;
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (state == NULL) {
        loader_log(in, fmi2Error, "fmi2GetFMUstate: no place for the state given (NULL)");
        return fmi2Error;
    }
    if (*state != NULL && known_state(in, "fmi2GetFMUstate", *state) == NULL) return fmi2Error;
    enter_python(in);
    status = merged(in, real.GetFMUstate(in->inner, &inner));
    if (status > fmi2Warning || inner == NULL) {
        if (inner != NULL) real.FreeFMUstate(in->inner, &inner);
        return fmi2Error;
    }
    return hand_out(in, "fmi2GetFMUstate", inner, state, status);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *in = instance_of(c);
    SavedState *s;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if ((s = known_state(in, "fmi2SetFMUstate", state)) == NULL) return fmi2Error;
    FORWARD(c, SetFMUstate(in_->inner, s->inner));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *in = instance_of(c);
    SavedState *s;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (state == NULL || *state == NULL) return fmi2OK;  /* nothing to free */
    if ((s = known_state(in, "fmi2FreeFMUstate", *state)) == NULL) return fmi2Error;
    enter_python(in);
    drop_state(in, s);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    Instance *in = instance_of(c);
    SavedState *s;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if ((s = known_state(in, "fmi2SerializedFMUstateSize", state)) == NULL) return fmi2Error;
    if (size == NULL) {
        loader_log(in, fmi2Error, "fmi2SerializedFMUstateSize: no place for the size given (NULL)");
        return fmi2Error;
    }
    FORWARD(c, SerializedFMUstateSize(in_->inner, s->inner, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    Instance *in = instance_of(c);
    SavedState *s;
    size_t needed = 0;
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if ((s = known_state(in, "fmi2SerializeFMUstate", state)) == NULL) return fmi2Error;
    enter_python(in);
    status = merged(in, real.SerializedFMUstateSize(in->inner, s->inner, &needed));
    if (status > fmi2Warning) return status;
    if (bytes == NULL || size < needed) {
        loader_log(in, fmi2Error, "fmi2SerializeFMUstate: %zu bytes given, the state needs %zu "
                   "(fmi2SerializedFMUstateSize)", bytes == NULL ? (size_t)0 : size, needed);
        return fmi2Error;
    }
    FORWARD(c, SerializeFMUstate(in_->inner, s->inner, bytes, needed));  /* pythonfmu copies what it is told */
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    Instance *in = instance_of(c);
    Rom2fmuStateHeader head;
    fmi2FMUstate inner = NULL;
    fmi2Status status;
    const char *why = NULL;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (state == NULL) why = "no place for the state given (NULL)";
    else if (bytes == NULL || size < sizeof head) why = "fewer bytes than a state's header";
    else {
        memcpy(&head, bytes, sizeof head);
        if (memcmp(head.magic, ROM2FMU_STATE_MAGIC, sizeof head.magic) != 0) why = "not a rom2fmu FMU state";
        else if (head.version != ROM2FMU_STATE_VERSION || head.header_size != sizeof head)
            why = "a state of another rom2fmu format version";
        else if (memcmp(head.identity, in->shared->identity, sizeof head.identity) != 0)
            why = "a state of another FMU (its network or version differs)";
        else if (head.payload_size != size - sizeof head) why = "truncated or padded: its size does not match";
    }
    if (why != NULL) {
        loader_log(in, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes: %s; refused", size, why);
        return fmi2Error;
    }
    if (*state != NULL && known_state(in, "fmi2DeSerializeFMUstate", *state) == NULL) return fmi2Error;
    enter_python(in);
    status = merged(in, real.DeSerializeFMUstate(in->inner, bytes, size, &inner));
    if (status > fmi2Warning || inner == NULL) {
        if (inner != NULL) real.FreeFMUstate(in->inner, &inner);
        return fmi2Error;
    }
    return hand_out(in, "fmi2DeSerializeFMUstate", inner, state, status);
}
