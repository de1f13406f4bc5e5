"""A protocol demo: commands for a team go through a lossy, corrupting in-memory link and back.

It exercises encode, the CRC checks and the typed errors end to end and prints what arrived,
what was corrupted (and caught) and what was lost. It is not a radio model (see sim_radio).
"""

import argparse
import random
import sys

import protocol
from protocol.messages import Command, Feedback


def run(robots: int, frames: int, loss: float, corrupt: float, seed: int) -> dict[str, int]:
    rng = random.Random(seed)
    counts = {"sent": 0, "delivered": 0, "lost": 0, "crc_errors": 0, "answered": 0}
    for n in range(frames):
        for robot_id in range(robots):
            cmd = Command(robot_id=robot_id, seq=n % 256, vx_m_s=rng.uniform(-3, 3), vy_m_s=rng.uniform(-3, 3),
                          omega_rad_s=rng.uniform(-10, 10), kick_m_s=rng.choice([0.0, 4.0]), kicker_arm=True)
            cmd.vx_m_s, cmd.vy_m_s = round(cmd.vx_m_s, 3), round(cmd.vy_m_s, 3)
            frame = bytearray(protocol.encode(cmd))
            counts["sent"] += 1
            if rng.random() < loss:
                counts["lost"] += 1
                continue
            if rng.random() < corrupt:
                frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
            try:
                received = protocol.decode(bytes(frame))
            except protocol.CrcError:
                counts["crc_errors"] += 1
                continue
            counts["delivered"] += 1
            reply = Feedback(robot_id=received.robot_id, seq=received.seq, battery_v=16.2,
                             vx_m_s=received.vx_m_s, vy_m_s=received.vy_m_s)
            if protocol.decode(protocol.encode(reply)).seq == cmd.seq:
                counts["answered"] += 1
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=11)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--loss", type=float, default=0.05)
    parser.add_argument("--corrupt", type=float, default=0.02)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    counts = run(args.robots, args.frames, args.loss, args.corrupt, args.seed)
    print(f"{args.robots} robots x {args.frames} frames through a link with {args.loss:.0%} loss "
          f"and {args.corrupt:.0%} bit flips")
    for key, value in counts.items():
        print(f"  {key:>10}: {value}")
    accounted = counts["delivered"] + counts["lost"] + counts["crc_errors"]
    print(f"  every frame accounted for: {accounted == counts['sent']}")
    return 0 if accounted == counts["sent"] else 1


if __name__ == "__main__":
    sys.exit(main())
