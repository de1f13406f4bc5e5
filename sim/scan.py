"""The channel survey on the simulator: the board's own portable survey (basestation.board.scan)
on a simulated board node (sim_radio's register-level chip and the project's driver), on an air
shared with interferers (sim_radio.interference), run as fast as the simulation goes. What
`mrl-sim scan` prints; `basestation scan --port sim://?interferers=...` runs the same survey on
a wall-clock-paced board over the serial link instead.
"""

from __future__ import annotations

from basestation.board.scan import DWELL_US, SETTLE_US, SWEEPS, ChannelScanner
from basestation.profiles import Profile, get_profile
from basestation.scan import ScanResult
from protocol.radio import CHANNEL_MAX
from sim.board import radios_ready_us
from sim_radio import Simulator
from sim_radio.interference import Interferer, parse_interferers

STEP_US = 10_000  # the simulation advances in these steps until the survey is done


def simulate_scan(
    interferers: str | list[Interferer] | None = None,
    sweeps: int = SWEEPS,
    dwell_us: int = DWELL_US,
    profile: str | Profile = "nrf24-2mbps",
    seed: int = 0,
    start_s: float = 0.0,
) -> ScanResult:
    """Survey every channel `sweeps` times from `start_s` of simulated time (so interferers
    switched on later can be caught) on a board node alone on the air with `interferers`."""
    profile = get_profile(profile)
    sim = Simulator(profile, seed=seed)
    chosen = parse_interferers(interferers) if not isinstance(interferers, list) else interferers
    for interferer in chosen:
        sim.add_interferer(interferer)
    node = sim.add_node("board")
    sim.run_until(max(radios_ready_us(profile), round(start_s * 1e6)))
    scanner = ChannelScanner(node.radio, node.clock, node.timer)
    done: list[ChannelScanner] = []
    scanner.start(sweeps, dwell_us, done.append)
    # each channel takes settling, dwell and the driver's SPI time (far less than the settling)
    limit_us = sim.now_us + 2 * sweeps * (CHANNEL_MAX + 1) * (SETTLE_US + dwell_us + SETTLE_US)
    while not done:
        if sim.now_us > limit_us:
            raise RuntimeError(f"the simulated survey did not end by {limit_us} us")
        sim.run_for(STEP_US)
    specs = "; ".join(i.spec for i in chosen) or "no interferer"
    return ScanResult(scanner.sweeps_done, dwell_us, list(scanner.hits), f"the simulator ({specs})")
