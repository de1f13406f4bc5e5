"""Encode and decode rates (frames/s) of every frame with construct plain, construct compiled and
the portable codec (under CPython, and under the real micropython command).

The public `protocol.decode` path (length + crcmod CRC + compiled struct) is measured separately
because it is what the PC side calls. Each figure is the best of five timed batches.
"""

import subprocess
import sys
import timeit
from pathlib import Path

import protocol
from protocol import codec
from protocol import portable as pp
from protocol.golden import BROADCASTS, COMMANDS, FEEDBACKS
from protocol.messages import Broadcast, Command, Feedback

ROOT = Path(__file__).resolve().parent.parent
MICROPYTHON = Path(sys.executable).parent / "micropython"

SAMPLES = {
    "command (12 B)": COMMANDS[1][1],
    "feedback (12 B)": FEEDBACKS[0][1],
    "broadcast (128 B)": BROADCASTS[0][1],
}

MPY_SCRIPT = """
import sys, time
sys.path.insert(0, {root!r})
from protocol import portable as pp
from protocol.messages import Command, Feedback
from protocol.golden import COMMANDS, FEEDBACKS
def rate(fn, n):
    t0 = time.ticks_us()
    for _ in range(n):
        fn()
    return n * 1000000 // max(1, time.ticks_diff(time.ticks_us(), t0))
cbuf = bytearray(12); cmd = COMMANDS[1][1]; pp.encode_command_into(cbuf, cmd); out = Command()
fbuf = bytearray(12); fb = FEEDBACKS[0][1]; pp.encode_feedback_into(fbuf, fb); fout = Feedback()
print("command", rate(lambda: pp.decode_command_into(out, cbuf), 20000), rate(lambda: pp.encode_command_into(cbuf, cmd), 20000))
print("feedback", rate(lambda: pp.decode_feedback_into(fout, fbuf), 20000), rate(lambda: pp.encode_feedback_into(fbuf, fb), 20000))
"""


def rate(func, batch: int) -> float:
    best = min(timeit.repeat(func, number=batch, repeat=5))
    return batch / best


def portable_pair(message: Command | Feedback | Broadcast):
    if isinstance(message, Command):
        buf = bytearray(pp.COMMAND_LEN)
        out = Command()
        return (lambda: pp.decode_command_into(out, buf)), (lambda: pp.encode_command_into(buf, message)), buf
    if isinstance(message, Feedback):
        buf = bytearray(pp.FEEDBACK_LEN)
        out = Feedback()
        return (lambda: pp.decode_feedback_into(out, buf)), (lambda: pp.encode_feedback_into(buf, message)), buf
    buf = bytearray(pp.BROADCAST_LEN)
    frame = Broadcast()
    return (
        (lambda: pp.decode_broadcast_into(frame, buf, Command)),
        (lambda: pp.encode_broadcast_into(buf, message)),
        buf,
    )


def micropython_rates() -> dict[str, tuple[int, int]]:
    if not MICROPYTHON.exists():
        return {}
    result = subprocess.run(
        [str(MICROPYTHON), "-c", MPY_SCRIPT.format(root=str(ROOT))], capture_output=True, text=True, check=True
    )
    rates = {}
    for line in result.stdout.split("\n"):
        if line:
            name, dec, enc = line.split()
            rates[name] = (int(dec), int(enc))
    return rates


def main() -> None:
    print("| frame | codec | decode /s | encode /s |")
    print("|---|---|---:|---:|")
    for label, message in SAMPLES.items():
        frame = protocol.encode(message)
        batch = 2000 if len(frame) == pp.BROADCAST_LEN else 10000
        for name, variant in (("construct plain", codec.PLAIN), ("construct compiled", codec.COMPILED)):
            dec = rate(lambda v=variant, f=frame: v.decode(f), batch)
            enc = rate(lambda v=variant, m=message: v.encode(m), batch)
            print(f"| {label} | {name} | {dec:,.0f} | {enc:,.0f} |")
        dec = rate(lambda f=frame: protocol.decode(f), batch)
        enc = rate(lambda m=message: protocol.encode(m), batch)
        print(f"| {label} | protocol.decode/encode | {dec:,.0f} | {enc:,.0f} |")
        decode, encode, buf = portable_pair(message)
        encode()
        print(f"| {label} | portable (CPython) | {rate(decode, batch * 10):,.0f} | {rate(encode, batch * 10):,.0f} |")
    for name, (dec, enc) in micropython_rates().items():
        print(f"| {name} (12 B) | portable (micropython) | {dec:,} | {enc:,} |")
    print("\nTargets: protocol.decode of 12-byte frames >= 100,000/s; portable codec >= 1,000,000/s (CPython).")
