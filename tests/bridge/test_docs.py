"""The bus-load table of docs/bridge.md is what the DBC's frames give."""

from __future__ import annotations

from pathlib import Path

from elhs_daq_bridge.frames import Codec, bus_load, frame_bits

DOC = Path(__file__).resolve().parents[2] / "docs" / "bridge.md"


def test_frame_bits_of_an_8_byte_standard_frame() -> None:
    assert frame_bits(8, worst_case_stuffing=False) == 111
    assert frame_bits(8) == 111 + 24


def test_the_documented_bus_load_is_computed_from_the_dbc() -> None:
    text = DOC.read_text()
    codec = Codec()
    for label, rate in (("1 Mbit/s", 1_000_000), ("500 kbit/s", 500_000)):
        load = bus_load(codec, rate)
        row = f"| {label} | {100 * load['best']:.1f} % | {100 * load['worst']:.1f} % |"
        assert row in text, f"docs/bridge.md bus load row for {label} should read: {row}"


ROOT = DOC.parents[1]
BRIDGE_SRC = ROOT / "src" / "elhs_daq_bridge" / "elhs_daq_bridge"


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n### ", start + len(heading))
    return text[start : end if end > 0 else None]


def _code_lines(text: str) -> list[str]:
    lines, inside = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            inside = not inside
            continue
        if inside:
            lines.append(line.strip())
    return lines


def test_every_arm_refusal_is_in_the_troubleshooting_table() -> None:
    from elhs_daq_bridge.arming import ArmRefusal

    table = _section(DOC.read_text(), "### Arm refusals")
    for reason in ArmRefusal:
        assert f"| `{reason.value}: " in table, f"docs/bridge.md: no row for {reason.value}"


def test_every_fault_the_bridge_latches_is_in_the_troubleshooting_table() -> None:
    """Each literal fault text of the bridge (up to its first value) has its row."""
    import re

    table = _section(DOC.read_text(), "### Faults")
    texts = set()
    for path in (BRIDGE_SRC / "bridge_core.py", BRIDGE_SRC / "bridge_node.py"):
        src = path.read_text()
        texts |= {m.strip() for m in re.findall(r'\.?fault\(\s*f?"([^"{(]+)', src)}
        texts |= {f"CAN bus {k}" for k in re.findall(r'bus_error\("([a-z_]+)"\)', src)}
    texts.discard("CAN bus error_frame")  # counted, not a fault (bus_error's first branch)
    assert len(texts) >= 10, texts
    for text in sorted(texts):
        assert f"`{text}" in table, f"docs/bridge.md: no fault row for {text!r}"


def test_the_procedures_commands_name_what_exists() -> None:
    """make variables the Makefile passes on, ros2 run executables the packages install,
    lifecycle transitions the bridge has."""
    import re

    text = DOC.read_text()
    makefile = (ROOT / "Makefile").read_text()
    run_args = makefile[makefile.index("RUN_ARGS =") : makefile.index(".PHONY")]
    lines = _code_lines(text)
    assert any(ln.startswith("make run PLANT=rig") for ln in lines)
    for line in lines:
        if line.startswith("make run"):
            for var in re.findall(r"\b([A-Z_]+)=", line):
                assert f"$({var})" in run_args, f"{line}: make run does not take {var}"
        if line.startswith("ros2 run "):
            pkg, exe = line.split()[2:4]
            setup = (ROOT / "src" / pkg / "setup.py").read_text()
            assert f'"{exe} = ' in setup, f"{line}: {pkg} installs no {exe}"
        if "lifecycle set" in line:
            transition = line.split()[-1]
            assert transition in {"configure", "activate", "deactivate", "cleanup", "shutdown"}
            assert line.split()[-2] == "/elhs/daq_bridge", line
