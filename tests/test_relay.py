"""The multi-host tests' user-space link (tests/relay.py): what it changes in a frame."""

from __future__ import annotations

import struct

from relay import clear_udp_checksum


def ipv4_udp_frame(payload: bytes, frag_offset_words: int = 0, more: bool = False) -> bytes:
    """An Ethernet + IPv4 frame of protocol UDP whose IP payload is ``payload``."""
    eth = b"\xff" * 6 + b"\x02" * 6 + b"\x08\x00"
    flags = (0x2000 if more else 0) | frag_offset_words
    ip = struct.pack(
        "!BBHHHBBH4s4s", 0x45, 0, 20 + len(payload), 7, flags, 64, 17, 0,
        bytes([10, 0, 0, 1]), bytes([10, 0, 0, 2]),
    )  # fmt: skip
    return eth + ip + payload


def test_a_whole_datagram_has_its_udp_checksum_cleared_and_nothing_else():
    udp = struct.pack("!HHHH", 7400, 7410, 8 + 24, 0xBEEF) + bytes(range(24))
    out = clear_udp_checksum(ipv4_udp_frame(udp))
    assert out[34 + 6 : 34 + 8] == b"\x00\x00"
    assert out[:40] == ipv4_udp_frame(udp)[:40] and out[42:] == ipv4_udp_frame(udp)[42:]


def test_the_first_fragment_is_cleared_and_the_others_pass_untouched():
    """A datagram larger than the MTU goes as IP fragments: only the first has the UDP
    header; clearing two bytes of any other would corrupt the datagram."""
    first = ipv4_udp_frame(struct.pack("!HHHH", 7400, 7410, 3000, 0xBEEF) + b"a" * 40, more=True)
    assert clear_udp_checksum(first)[40:42] == b"\x00\x00"
    for offset, more in ((185, True), (370, False)):  # in 8-byte words
        frag = ipv4_udp_frame(bytes(range(200, 248)), offset, more)
        assert clear_udp_checksum(frag) == frag


def test_other_frames_pass_untouched():
    arp = b"\xff" * 6 + b"\x02" * 6 + b"\x08\x06" + bytes(28)
    assert clear_udp_checksum(arp) == arp
    tcp = bytearray(ipv4_udp_frame(bytes(40)))
    tcp[23] = 6
    assert clear_udp_checksum(bytes(tcp)) == bytes(tcp)
