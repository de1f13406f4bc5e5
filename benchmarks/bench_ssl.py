"""The league's protocols: how fast a detection packet of a full field (22 robots, a ball) is
decoded and tracked (host_ai.ssl.vision.VisionInput into the tracker), and the protocol
server's real-time factor (simulated over wall seconds) for several robot counts, each world
run for 2 simulated seconds with its camera publishing to a discarding address.

Each rate is the best of three timed batches.
"""

import time

from host_ai.ssl.proto.vision.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from host_ai.ssl.vision import VisionInput
from host_ai.world.tracker import Tracker, TrackerConfig
from sim.ssl_server import START, ServerConfig, SslSimServer

FRAMES = 600
SERVER_TEAMS = [(2, 0), (3, 3), (6, 6), (11, 11)]
SIMULATED_S = 2.0


def packets() -> list[bytes]:
    out = []
    for k in range(FRAMES):
        packet = SSL_WrapperPacket()
        frame = packet.detection
        frame.frame_number, frame.camera_id = k, 0
        frame.t_capture, frame.t_sent = 1000.0 + k / 60, 1000.004 + k / 60
        frame.balls.add(confidence=0.9, x=10.0 * k, y=100.0, pixel_x=0, pixel_y=0)
        for group, sign in ((frame.robots_yellow, 1), (frame.robots_blue, -1)):
            for robot_id, (x, y) in enumerate(START):
                group.add(confidence=0.9, robot_id=robot_id, x=sign * x * 1000, y=sign * y * 1000, orientation=0.0,
                          pixel_x=0, pixel_y=0)
        out.append(packet.SerializeToString())
    return out


def decode_rate() -> float:
    data = packets()
    best = 0.0
    for _ in range(3):
        vision = VisionInput(Tracker(TrackerConfig()))
        started = time.perf_counter()
        for k, datagram in enumerate(data):
            vision.feed(datagram, 0.01 + k / 60)
        best = max(best, FRAMES / (time.perf_counter() - started))
    return best


def server_factor(yellow: int, blue: int) -> float:
    config = ServerConfig(base_port=0, vision="udp://127.0.0.1:9", yellow=yellow, blue=blue)
    with SslSimServer(config) as server:
        server.world.start()
        server.sim.every(round(1e6 / config.vision_hz), server._camera)
        started = time.perf_counter()
        server.sim.run_for(round(SIMULATED_S * 1e6))
        return SIMULATED_S / (time.perf_counter() - started)


def main() -> None:
    size = len(packets()[0])
    print(f"detection packet of {size} bytes (22 robots and a ball) decoded and tracked: {decode_rate():.0f} frames/s")
    print()
    print("| yellow | blue | real-time factor |")
    print("|---:|---:|---:|")
    for yellow, blue in SERVER_TEAMS:
        print(f"| {yellow} | {blue} | {server_factor(yellow, blue):.2f} |")


if __name__ == "__main__":
    main()
