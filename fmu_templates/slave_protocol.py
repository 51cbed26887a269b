"""The slave's side of the protocol with the FMU's C loader (see ``rom2fmu_protocol.h``).

Travels in the FMU as ``resources/<package>/slave_protocol.py`` (package names are unique per
FMU, so two FMUs in one process never share it). ``Shared`` and ``StateHeader`` are ctypes
mirrors of the header's two structs; tests/test_fmu_protocol.py compiles the header and checks
that every field sits at the same offset. A change here changes ``PROTOCOL_VERSION`` (or
``STATE_VERSION``) and the header with it.
"""
import ctypes
import os

PROTOCOL_VERSION = 1
INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, ERROR = range(5)
MODE_NAMES = ("instantiated", "initialization mode", "step mode", "terminated", "error")
STATE_MAGIC = b"R2FSTATE"
STATE_VERSION = 2
IDENTITY_SIZE = 64


class Shared(ctypes.Structure):
    """``Rom2fmuShared``: filled by the slave, handed to the loader once by ``attach``."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("size", ctypes.c_uint32),
        ("n", ctypes.c_uint64),
        ("values", ctypes.c_void_p),
        ("slopes", ctypes.c_void_p),
        ("settable", ctypes.c_void_p),
        ("invalid", ctypes.c_void_p),
        ("step_function", ctypes.c_void_p),
        ("slave", ctypes.c_void_p),
        ("stop_time", ctypes.c_double),
        ("mode", ctypes.c_int32),
        ("reserved", ctypes.c_int32),
        ("identity", ctypes.c_char * IDENTITY_SIZE),
    ]


class StateHeader(ctypes.Structure):
    """``Rom2fmuStateHeader``: the start of every serialized FMU state."""

    _fields_ = [
        ("magic", ctypes.c_char * 8),
        ("version", ctypes.c_uint32),
        ("header_size", ctypes.c_uint32),
        ("payload_size", ctypes.c_uint64),
        ("identity", ctypes.c_char * IDENTITY_SIZE),
    ]


_loaders = {}  # path -> the loader library (one dlopen reference per loader file)


def attach(shared, loader_path):
    """Hand ``shared`` to the loader at ``loader_path`` if the process has loaded it (a Python
    host may run pythonfmu's binary directly: then there is no loader and nothing to do).
    Returns None when attached or when there is no loader, else why not."""
    lib = _loaders.get(loader_path)
    if lib is None:
        try:
            lib = ctypes.CDLL(loader_path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            return None  # not loaded in this process: no loader in front of pythonfmu
        _loaders[loader_path] = lib
    try:
        expected = tuple((ctypes.c_uint32 * 2).in_dll(lib, "rom2fmu_protocol"))
        attach_function = lib.rom2fmu_attach
    except (ValueError, AttributeError):
        return None  # pythonfmu's binary itself (an FMU exported without a C compiler)
    ours = (PROTOCOL_VERSION, ctypes.sizeof(Shared))
    if expected != ours:
        return (f"the loader speaks protocol version {expected[0]} ({expected[1]} bytes), "
                f"the slave {ours[0]} ({ours[1]} bytes)")
    shared.version, shared.size = ours
    attach_function.argtypes = [ctypes.c_void_p]
    attach_function.restype = ctypes.c_int
    code = attach_function(ctypes.addressof(shared))
    return None if code == 0 else f"the loader refused the slave's struct (code {code})"


def pack_state(identity, payload):
    """A serialized state: the header, then ``payload``."""
    header = StateHeader(STATE_MAGIC, STATE_VERSION, ctypes.sizeof(StateHeader), len(payload), identity)
    return bytes(header) + payload


def unpack_state(identity, data):
    """The payload of a serialized state; ValueError naming what is wrong with it."""
    size = ctypes.sizeof(StateHeader)
    if len(data) < size:
        raise ValueError(f"{len(data)} bytes: fewer than a state's header")
    header = StateHeader.from_buffer_copy(data[:size])
    if header.magic != STATE_MAGIC:
        raise ValueError("not a rom2fmu FMU state")
    if header.version != STATE_VERSION or header.header_size != size:
        raise ValueError(f"a state of format version {header.version}, this FMU reads {STATE_VERSION}")
    if header.identity != identity:
        raise ValueError("a state of another FMU (its network or version differs)")
    if header.payload_size != len(data) - size:
        raise ValueError("truncated or padded: its size does not match its header")
    return data[size:]
