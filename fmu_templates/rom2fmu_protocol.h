/*
 * The protocol between a rom2fmu FMU's C loader and its Python slave: one versioned struct.
 *
 * The slave (fmu_templates/slave_module.py, class _Shared, a ctypes mirror of Rom2fmuShared)
 * fills one Rom2fmuShared while it is constructed and hands its address to the loader once,
 * by calling the loader's exported rom2fmu_attach(). Both sides check the layout: the slave
 * compares rom2fmu_protocol[] (version, struct size) with its own before it calls, the loader
 * compares the struct's version and size fields with its own and refuses the instance (NULL
 * from fmi2Instantiate) when they differ. tests/test_fmu_protocol.py compiles this header and
 * compares every field's offset with the ctypes mirror.
 *
 * A change of any field, its type or its order changes ROM2FMU_PROTOCOL_VERSION.
 */
#ifndef ROM2FMU_PROTOCOL_H
#define ROM2FMU_PROTOCOL_H

#include <stdint.h>

#define ROM2FMU_PROTOCOL_VERSION 1u

/* The FMI 2.0 co-simulation states (Rom2fmuShared.mode), written by the slave. */
enum {
    ROM2FMU_INSTANTIATED = 0,
    ROM2FMU_INITIALIZATION = 1,
    ROM2FMU_STEPPING = 2,
    ROM2FMU_TERMINATED = 3,
    ROM2FMU_ERROR = 4
};

typedef struct {
    uint32_t version;      /* ROM2FMU_PROTOCOL_VERSION of the slave that filled it */
    uint32_t size;         /* sizeof(Rom2fmuShared) as the slave sees it */
    uint64_t n;            /* value references 0 .. n-1 are declared */
    double *values;        /* [n] every variable's value, by value reference */
    double *slopes;        /* [n] input slopes over the next step (fmi2SetRealInputDerivatives) */
    int8_t *settable;      /* [n] 1: an input the loader may write directly (cleared at terminate) */
    int8_t *invalid;       /* [n + 1] 1: an input holding a refused value; [n]: 1 when any may be */
    void *step_function;   /* PyObject *: the slave class's _plain_step(slave, t, h) (borrowed) */
    void *slave;           /* PyObject *: the slave itself (borrowed) */
    double stop_time;      /* written by the loader at fmi2SetupExperiment: +inf when undefined */
    int32_t mode;          /* ROM2FMU_INSTANTIATED ... ROM2FMU_ERROR, written by the slave */
    int32_t reserved;
    char identity[64];     /* the FMU's content hash (hex), written by the slave; see below */
} Rom2fmuShared;

/* A serialized FMU state starts with this header (little-endian, as the slave writes it); the
 * loader checks magic, version, identity and sizes before the bytes reach the slave. */
#define ROM2FMU_STATE_MAGIC "R2FSTATE"
#define ROM2FMU_STATE_VERSION 2u

typedef struct {
    char magic[8];          /* ROM2FMU_STATE_MAGIC, no terminator */
    uint32_t version;       /* ROM2FMU_STATE_VERSION */
    uint32_t header_size;   /* sizeof(Rom2fmuStateHeader) */
    uint64_t payload_size;  /* bytes after the header */
    char identity[64];      /* Rom2fmuShared.identity of the FMU that saved it */
} Rom2fmuStateHeader;

#endif
