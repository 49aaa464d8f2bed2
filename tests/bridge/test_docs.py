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
