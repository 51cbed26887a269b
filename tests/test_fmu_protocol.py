"""The FMU loader <-> slave protocol: one struct, whose C and Python layouts agree field by
field, and a handshake that refuses the instance when either side does not match the other."""
from __future__ import annotations

import ctypes
import importlib.util
import subprocess
import sys
import textwrap
from pathlib import Path

import fmpy
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.packaging import TEMPLATES


def _protocol():
    """fmu_templates/slave_protocol.py, as the FMU's package carries it."""
    spec = importlib.util.spec_from_file_location("rom2fmu_slave_protocol_under_test", TEMPLATES / "slave_protocol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _c_layout(tmp_path: Path, structs: dict[str, type]) -> dict[str, int]:
    """Offsets and sizes of every field the ctypes mirrors name, the struct sizes and the
    constants, as the C compiler lays out rom2fmu_protocol.h (a field missing in C does not compile)."""
    lines = []
    for c_name, mirror in structs.items():
        for field, _ in mirror._fields_:
            lines.append(f'printf("{c_name}.{field} %zu %zu\\n", offsetof({c_name}, {field}), '
                         f'sizeof((({c_name} *)0)->{field}));')
        lines.append(f'printf("{c_name} %zu 0\\n", sizeof({c_name}));')
    constants = ("ROM2FMU_PROTOCOL_VERSION", "ROM2FMU_STATE_VERSION", "ROM2FMU_INSTANTIATED",
                 "ROM2FMU_INITIALIZATION", "ROM2FMU_STEPPING", "ROM2FMU_TERMINATED", "ROM2FMU_ERROR")
    lines += [f'printf("{name} %u 0\\n", (unsigned){name});' for name in constants]
    lines.append('printf("ROM2FMU_STATE_MAGIC %s 0\\n", ROM2FMU_STATE_MAGIC);')
    source = tmp_path / "layout.c"
    source.write_text("#include <stddef.h>\n#include <stdio.h>\n#include \"rom2fmu_protocol.h\"\n"
                      "int main(void)\n{\n    " + "\n    ".join(lines) + "\n    return 0;\n}\n")
    exe = tmp_path / "layout"
    subprocess.run(["cc", "-o", str(exe), str(source), f"-I{TEMPLATES}"], check=True, capture_output=True, timeout=60)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True, timeout=60).stdout
    return {name: (value, size) for name, value, size in (line.split() for line in out.splitlines())}


def test_c_and_python_layouts_agree(tmp_path):
    """Every field of both structs at the same offset with the same size, the same struct sizes,
    versions, modes and state magic on both sides."""
    p = _protocol()
    structs = {"Rom2fmuShared": p.Shared, "Rom2fmuStateHeader": p.StateHeader}
    c = _c_layout(tmp_path, structs)
    for c_name, mirror in structs.items():
        assert int(c[c_name][0]) == ctypes.sizeof(mirror), c_name
        for field, _ in mirror._fields_:
            descriptor = getattr(mirror, field)
            assert (int(c[f"{c_name}.{field}"][0]), int(c[f"{c_name}.{field}"][1])) == \
                (descriptor.offset, descriptor.size), f"{c_name}.{field}"
    assert int(c["ROM2FMU_PROTOCOL_VERSION"][0]) == p.PROTOCOL_VERSION
    assert int(c["ROM2FMU_STATE_VERSION"][0]) == p.STATE_VERSION
    assert [int(c[f"ROM2FMU_{m}"][0]) for m in ("INSTANTIATED", "INITIALIZATION", "STEPPING", "TERMINATED", "ERROR")] \
        == [p.INSTANTIATED, p.INITIALIZATION, p.STEPPING, p.TERMINATED, p.ERROR]
    assert c["ROM2FMU_STATE_MAGIC"][0].encode() == p.STATE_MAGIC
    assert p.Shared.identity.size == p.StateHeader.identity.size == p.IDENTITY_SIZE


def test_no_value_reference_offsets_remain():
    """The loader learns nothing through value references: no offset constants, no address reads."""
    for path in TEMPLATES.glob("*"):
        if path.suffix in (".c", ".h", ".py"):
            text = path.read_text()
            assert "VR_OFFSET" not in text and "vr_offset" not in text, path.name


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("protocol") / "demo.fmu"
    build_fmu(demo_network(points_per_cycle=201, cycles=1), path)
    return path


_INSTANTIATE = textwrap.dedent('''
    import sys
    import fmpy
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    md = fmpy.read_model_description(sys.argv[2])
    slave = FMU2Slave(guid=md.guid, unzipDirectory=sys.argv[1], modelIdentifier=md.coSimulation.modelIdentifier)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: print(message.decode()))
    try:
        slave.instantiate(callbacks=callbacks)
        print("instantiated")
    except Exception as err:
        print("refused:", err)
''')

#: in the FMU's copy of slave_protocol.py: what to replace, by what; and what the master must read
MISMATCHES = {
    "python_side": (("PROTOCOL_VERSION = 1", "PROTOCOL_VERSION = 7"),
                    "the loader speaks protocol version 1"),
    "c_side": (("shared.version, shared.size = ours", "shared.version, shared.size = ours[0] + 1, ours[1]"),
               "the loader refused the slave's struct (code -2)"),
    "no_handshake": (("lib = _loaders.get(loader_path)", "return None"),
                     "the slave did not attach to this loader"),
}


@pytest.mark.parametrize("case", list(MISMATCHES))
def test_a_mismatched_slave_is_refused(demo, tmp_path, case):
    """A slave of another protocol version (either side notices) or one that does not hand its
    struct over: fmi2Instantiate answers NULL with a message saying so (a child process: the
    edited package shares its name with the fixture's)."""
    (old, new), message = MISMATCHES[case]
    unzipped = Path(fmpy.extract(str(demo), unzipdir=str(tmp_path / "x")))
    (protocol,) = unzipped.glob("resources/rom2fmu_core_*/slave_protocol.py")
    text = protocol.read_text()
    assert old in text
    protocol.write_text(text.replace(old, new))
    script = tmp_path / "instantiate.py"
    script.write_text(_INSTANTIATE)
    proc = subprocess.run([sys.executable, str(script), str(unzipped), str(demo)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "refused: Failed to instantiate model" in proc.stdout and message in proc.stdout, proc.stdout
