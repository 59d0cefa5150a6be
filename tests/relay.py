"""A user-space link: forwards Ethernet frames between two interfaces after a delay,
dropping a chosen fraction (the kernel here has no netem).  Bounded: it stops by
itself after --duration seconds.

    ip netns exec NS python relay.py IF_A IF_B --delay-ms 1 --loss 0.05 --duration 120

The delay applies to each direction (a link with that one-way latency); each IP frame
is lost independently with probability --loss (seeded, reproducible)."""

from __future__ import annotations

import argparse
import heapq
import os
import random
import select
import signal
import socket
import sys
import time

ETH_P_ALL = 0x0003


def clear_udp_checksum(frame: bytes) -> bytes:
    """An IPv4/UDP frame with its UDP checksum set to 0 ("none", valid over IPv4).  A
    veth hands a packet socket its frames before the checksum is filled in (the offload
    is left to hardware that is not there), so a frame sent on as captured would be
    dropped by the receiver for a bad checksum.

    Only a datagram's first fragment carries the UDP header: the others are payload from
    their first byte on and pass as they are (clearing "the checksum" of one would
    overwrite two bytes of the datagram: a large RTPS message, such as a discovery
    announcement, would arrive corrupted and be dropped)."""
    if len(frame) < 42 or frame[12:14] != b"\x08\x00" or frame[23] != 17:
        return frame
    if ((frame[20] & 0x1F) << 8 | frame[21]) != 0:  # a fragment offset: not the first
        return frame
    ihl = (frame[14] & 0x0F) * 4
    at = 14 + ihl + 6
    return frame[:at] + b"\x00\x00" + frame[at + 2 :]


def open_raw(ifname: str) -> socket.socket:
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.bind((ifname, 0))
    s.setblocking(False)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    return s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--delay-ms", type=float, default=0.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=300.0)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    sa, sb = open_raw(args.a), open_raw(args.b)
    other = {sa.fileno(): sb, sb.fileno(): sa}
    socks = [sa, sb]
    delay = args.delay_ms / 1000.0
    queue: list[tuple[float, int, socket.socket, bytes]] = []
    seq = 0
    end = time.monotonic() + args.duration
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    counts = {"forwarded": 0, "dropped": 0, "fragments": 0}
    print(f"relay {args.a} <-> {args.b}: delay {args.delay_ms} ms, loss {args.loss}", flush=True)
    while True:
        now = time.monotonic()
        if now >= end or stop:
            break
        while queue and queue[0][0] <= now:
            _, _, out, frame = heapq.heappop(queue)
            try:
                out.send(frame)
                counts["forwarded"] += 1
            except OSError:
                counts["dropped"] += 1  # the other side is down: the frame is lost
        timeout = min(end - now, queue[0][0] - now if queue else 0.05)
        ready, _, _ = select.select(socks, [], [], max(0.0, timeout))
        for s in ready:
            while True:
                try:
                    frame, addr = s.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                if addr[2] == socket.PACKET_OUTGOING:
                    continue  # what this relay sent itself
                # the loss hits IP packets; ARP passes (a lost ARP exchange would hold a
                # host's packets for a second, which is the kernel's retry, not the link)
                if args.loss and frame[12:14] == b"\x08\x00" and rng.random() < args.loss:
                    counts["dropped"] += 1
                    continue
                seq += 1
                if frame[12:14] == b"\x08\x00" and frame[20:22] not in (b"\x00\x00", b"\x40\x00"):
                    counts["fragments"] += 1  # a piece of a datagram larger than the MTU
                out = other[s.fileno()]
                heapq.heappush(
                    queue, (time.monotonic() + delay, seq, out, clear_udp_checksum(frame))
                )
    print(f"relay stopped: {counts}", flush=True)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
