"""The discrete-event engine: one 2.4 GHz channel set shared by simulated nRF24L01+ nodes.

Time is an integer count of microseconds. Events sit in a heapq of (t_us, seq, fn, arg) tuples;
`seq` keeps equal-time events in scheduling order, so a run is a pure function of the seed and
the calls made. The air lives here: who hears a packet (mode, channel, address at its start and
for its whole length), collisions (any two overlapping transmissions on one channel are lost at
every receiver), per-link loss models and per-channel time models, interferers (other
transmitters on the band, sim_radio.interference), the fault-injection hook, and observation (subscribers
and an optional JSONL trace; no event object is built while nobody listens).

Deliberately not modelled: geometry and path loss (every node hears every other), RSSI and
the capture effect (an overlap always destroys both packets), adjacent-channel interference,
multipath, clock drift between nodes (all clocks read the simulator's time).
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable
from typing import IO, Any

from basestation.profiles import Profile, get_profile
from drivers.nrf24l01 import NRF24L01
from sim_radio.air import Air, AirNode, Periodic, Transmission
from sim_radio.bus import DigitalInOut
from sim_radio.chip import Nrf24Chip
from sim_radio.faults import Delivery, Packet
from sim_radio.interference import Interferer, Schedule, parse_interferer
from sim_radio.loss import ChannelLossModel, ChannelState, LossModel, NoLoss, parse_loss_spec

EVENT_KINDS = (
    "tx_start",  # a packet (or ACK) starts on air
    "tx_end",  # it ends
    "delivered",  # a receiver's RX FIFO got it
    "dropped",  # a receiver that should have had it did not; see `cause`
    "collision",  # it overlapped another transmission on its channel
    "ack",  # a PTX received the ACK for its packet
    "retransmit",  # a PTX got no ACK and will send again (after ARD)
    "max_rt",  # a PTX gave up after ARC retransmits
    "fault",  # the manipulator changed the packet (delay, corruption, duplicates)
)

DROP_CAUSES = (
    "loss",  # the link's loss model (or its channel's time model)
    "collision",
    "interference",  # it overlapped an interferer's transmission on its channel
    "not_listening",  # not in RX (or still settling) at the packet's start, or left RX during it
    "address",  # nobody has a pipe at that address
    "channel",  # the intended receiver listens on another channel
    "powered_off",  # the intended receiver is switched off
    "fault",  # the manipulator dropped it
    "crc",  # corrupted beyond the radio CRC (manipulator), or the sender was cut off mid-packet
    "format",  # the receiver's data rate, CRC length or payload-length setting differs
    "duplicate",  # the chip's PID/CRC check discarded a retransmission (it is still ACKed)
    "rx_fifo_full",  # the 3-deep RX FIFO was full (the packet is not ACKed)
)


class Event:
    """What subscribers receive. `dst` is a node name or None; `cause` only on drops."""

    __slots__ = ("kind", "t_us", "src", "dst", "channel", "length", "cause", "is_ack")

    def __init__(
        self,
        kind: str,
        t_us: int,
        src: str,
        dst: str | None,
        channel: int,
        length: int,
        cause: str | None = None,
        is_ack: bool = False,
    ) -> None:
        self.kind = kind
        self.t_us = t_us
        self.src = src
        self.dst = dst
        self.channel = channel
        self.length = length
        self.cause = cause
        self.is_ack = is_ack

    def as_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.__slots__}

    def __repr__(self) -> str:
        cause = f" cause={self.cause}" if self.cause else ""
        ack = " ack" if self.is_ack else ""
        return (
            f"<Event {self.kind} t={self.t_us} {self.src}->{self.dst} ch={self.channel} "
            f"len={self.length}{cause}{ack}>"
        )


def node_costs(profile: str | Profile) -> dict[str, Any]:
    """An AirNode's MCU costs (sim_radio.air, sim_radio.bus) from a radio profile."""
    p = get_profile(profile)
    return {
        "spi_clock_hz": p.spi_clock_hz,
        "spi_transaction_us": p.spi_transaction_overhead_us,
        "gpio_write_us": p.gpio_write_us,
        "mcu_rx_us": p.mcu_processing_us,
        "mcu_tx_us": p.mcu_tx_us,
        "irq_latency_us": p.irq_latency_us,
        "power_up_us": p.power_up_us,
    }


def driver_settings(profile: str | Profile) -> dict[str, Any]:
    """The project's driver's (drivers.nrf24l01.NRF24L01) settings from a radio profile."""
    p = get_profile(profile)
    return {
        "data_rate_bps": p.data_rate_bps,
        "address_width": p.address_width_bytes,
        "crc_bytes": p.crc_bytes,
        "ard_us": p.ard_us,
        "arc": p.arc,
    }


class Node(AirNode):
    """A radio-carrying device: its MCU's `clock` and `timer`, its nRF24L01+ (`chip`) on the SPI
    bus `spi` with pins `ce_pin`, `csn_pin` and `irq_pin`, `radio` (the project's driver on that
    chip, or None for a bare node a third-party driver is given), and `powered` (its supply).

    The MCU's time: radio traffic costs SPI and pin time (sim_radio.bus) at the profile's SPI
    clock, accumulated in `cursor_us` during a callback, so `clock.ticks_us()` reads the time
    after those costs, as a real MCU would."""

    def __init__(
        self, sim: Simulator, name: str, index: int, link: LossModel | ChannelLossModel | None,
        driver: bool,
    ) -> None:
        super().__init__(sim, name, **node_costs(sim.profile))
        self.index = index
        self.link = link
        self._sim = sim
        self._driver = driver
        self.radio: NRF24L01 | None = self._boot_driver() if driver else None

    def digital_io(self, line: str) -> DigitalInOut:
        """One of the pins as a `digitalio.DigitalInOut` (for CircuitPython-style drivers)."""
        return DigitalInOut({"ce": self.ce_pin, "csn": self.csn_pin, "irq": self.irq_pin}[line])

    def _boot_driver(self) -> NRF24L01:
        """The project's driver, configured from the simulator's profile (the MCU's boot)."""
        return self.driver(**driver_settings(self._sim.profile))

    @property
    def powered(self) -> bool:
        return self._powered

    @powered.setter
    def powered(self, on: bool) -> None:
        """Switch the supply. Off loses the chip's state and the MCU's; on boots: the chip is
        at its reset values and the node's driver (if it has one) initialises it afresh."""
        on = bool(on)
        if on == self._powered:
            return
        self._powered = on
        self._gen += 1
        self.timer.cancel()
        self.chip._supply_lost()
        self.cursor_us = float(self._sim._now)
        if on:
            self.ce_pin._level = 0
            self.csn_pin._level = 1
            if self._driver:
                self.radio = self._boot_driver()

    def __repr__(self) -> str:
        return f"<Node {self.name} {self.chip.state}{'' if self._powered else ' off'}>"


class _Link:
    """Loss state of one pair of nodes (both directions share it, as interference does): its
    packet models' own copies, and the time models whose channel states the simulator keeps."""

    __slots__ = ("models", "in_time", "rng")

    def __init__(
        self, models: list[LossModel], in_time: list[ChannelLossModel], rng: random.Random
    ) -> None:
        self.models = models
        self.in_time = in_time
        self.rng = rng

    def lost(self, sim: Simulator, channel: int) -> bool:
        lost = False
        for model in self.models:
            if model.lost(self.rng):
                lost = True
        for model in self.in_time:
            if sim._channel_state(model, channel).lost_at(sim._now, self.rng):
                lost = True
        return lost


class _QuotedNames(dict):
    """JSON text of each name, cause or None, computed once."""

    def __missing__(self, key: str | None) -> str:
        text = self[key] = json.dumps(key)
        return text


def _call(callback: Callable[[], None]) -> None:
    callback()


class Simulator(Air):
    """The simulated air and its clock. See docs/sim_radio.md for the model and the API."""

    def __init__(
        self,
        profile: str | Profile = "nrf24-2mbps",
        seed: int = 0,
        trace_path: str | None = None,
        loss: str | LossModel | ChannelLossModel | None = "none",
    ) -> None:
        super().__init__()
        self.profile = get_profile(profile)
        self.seed = seed
        self._nodes: dict[str, Node] = {}
        self._default_loss = parse_loss_spec(loss)
        self._pair_loss: dict[tuple[str, str], LossModel | ChannelLossModel] = {}
        self._links: dict[tuple[int, int], _Link | None] = {}
        self._channel_states: dict[tuple[str, int], ChannelState] = {}
        self._interferers: list[Schedule] = []
        self._jammers: dict[int, list[Schedule]] | None = None  # channel -> its interferers
        self._subscribers: list[Callable[[Event], None]] = []
        self._manipulator: Callable[[Packet], list[Delivery] | None] | None = None
        self._trace: IO[str] | None = None
        self._running = False
        self._quoted = _QuotedNames()
        if trace_path is not None:
            self._trace = open(trace_path, "w", encoding="utf-8")  # noqa: SIM115
            self._subscribers.append(self._write_trace)

    # ----- building -----

    def add_node(
        self, name: str, link: str | LossModel | ChannelLossModel | None = None,
        driver: bool = True,
    ) -> Node:
        """A node on the air. With `driver` (the default) its `radio` is the project's driver,
        initialised from the profile now (the chip is ready `power_up_us` later); without, the
        chip is at its reset values, for a driver of the caller's (docs/sim_radio.md)."""
        if not isinstance(name, str) or not name:
            raise ValueError("node name must be a non-empty string")
        if name in self._nodes:
            raise ValueError(f"node {name!r} already exists")
        model = None if link is None else parse_loss_spec(link)
        node = Node(self, name, len(self._nodes), model, driver)
        self._nodes[name] = node
        self._links.clear()
        return node

    def node(self, name: str) -> Node:
        try:
            return self._nodes[name]
        except KeyError:
            raise ValueError(f"no node {name!r}") from None

    @property
    def nodes(self) -> list[Node]:
        return list(self._nodes.values())

    def add_interferer(self, spec: str | Interferer) -> Interferer:
        """Another transmitter on the band (sim_radio.interference: an Interferer or one spec
        such as "wifi:ch=6,duty=0.5,on=20"): from its switch-on, our packets on the channels it
        covers that overlap its transmissions are lost ("interference") and chips listening there
        read RPD. Its train draws from `random.Random(f"{seed}/interferer{i}/{spec}")`, i its
        index in the order added."""
        interferer = parse_interferer(spec)
        index = len(self._interferers)
        schedule = Schedule(interferer, random.Random(f"{self.seed}/interferer{index}/{interferer.spec}"))
        self._interferers.append(schedule)
        jammers = self._jammers if self._jammers is not None else {}
        for channel in interferer.channels:
            jammers.setdefault(channel, []).append(schedule)
        self._jammers = jammers or None
        return interferer

    @property
    def interferers(self) -> list[Schedule]:
        """The interferers' schedules, in the order added (`interferer`, `bursts` so far)."""
        return list(self._interferers)

    def set_default_loss(self, spec: str | LossModel | ChannelLossModel | None) -> None:
        """Loss for links where neither node has its own `link` (resets every link's state; a
        time model's channel states go on: they belong to the channels)."""
        self._default_loss = parse_loss_spec(spec)
        self._links.clear()

    def set_link_loss(
        self, a: str, b: str, spec: str | LossModel | ChannelLossModel | None
    ) -> None:
        """Loss for the one link between nodes `a` and `b`, overriding their own and the
        default (None removes the override). Resets every link's state."""
        key = tuple(sorted((self.node(a).name, self.node(b).name)))
        if spec is None:
            self._pair_loss.pop(key, None)
        else:
            self._pair_loss[key] = parse_loss_spec(spec)
        self._links.clear()

    # ----- running -----

    @property
    def now_us(self) -> int:
        return self._now

    def schedule_at(self, t_us: int, callback: Callable[[], None]) -> None:
        """Call `callback()` at simulated time `t_us` (an integer >= now)."""
        if not isinstance(t_us, int):
            raise TypeError(f"t_us must be an integer number of microseconds, got {t_us!r}")
        if t_us < self._now:
            raise ValueError(f"t_us={t_us} is in the past (now is {self._now})")
        self._push(t_us, _call, callback)

    def every(
        self, period_us: int, callback: Callable[[], None], start_us: int | None = None
    ) -> Periodic:
        """Call `callback()` at `start_us`, `start_us + period_us`, ... until the returned
        handle's `cancel()`. `start_us` defaults to now (the first call then comes after the
        events already queued for now). Periods are exact integer microseconds: call k is at
        `start_us + k * period_us` however many calls there were."""
        if not isinstance(period_us, int) or isinstance(period_us, bool):
            raise TypeError(f"period_us must be an integer number of microseconds, got {period_us!r}")
        if period_us <= 0:
            raise ValueError(f"period_us must be positive, got {period_us}")
        if not callable(callback):
            raise TypeError(f"callback must be callable, got {callback!r}")
        if start_us is None:
            start_us = self._now
        elif not isinstance(start_us, int) or isinstance(start_us, bool):
            raise TypeError(f"start_us must be an integer number of microseconds, got {start_us!r}")
        elif start_us < self._now:
            raise ValueError(f"start_us={start_us} is in the past (now is {self._now})")
        return super().every(period_us, callback, start_us)

    def run_until(self, t_us: int) -> None:
        """Process every event at or before `t_us`; afterwards `now_us == t_us`."""
        if t_us < self._now:
            raise ValueError(f"cannot run back to {t_us} (now is {self._now})")
        if self._running:
            raise RuntimeError("run_until called from inside a simulator callback")
        self._running = True
        try:
            super().run_until(t_us)
        finally:
            self._running = False
        if self._trace is not None:
            self._trace.flush()

    def run_for(self, dt_us: int) -> None:
        self.run_until(self._now + dt_us)

    # ----- observing and faults -----

    def subscribe(self, callback: Callable[[Event], None]) -> None:
        self._subscribers.append(callback)

    def unsubscribe(self, callback: Callable[[Event], None]) -> None:
        self._subscribers.remove(callback)

    def set_manipulator(self, fn: Callable[[Packet], list[Delivery] | None] | None) -> None:
        self._manipulator = fn

    def close(self) -> None:
        if self._trace is not None:
            self._trace.close()
            self._subscribers.remove(self._write_trace)
            self._trace = None

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write_trace(self, event: Event) -> None:
        """One JSON line per event, the same text as json.dumps(event.as_dict()) without spaces,
        formatted by hand: the trace is the slowest observer, and names repeat."""
        quoted = self._quoted
        line = (
            f'{{"kind":"{event.kind}","t_us":{event.t_us},"src":{quoted[event.src]},'
            f'"dst":{quoted[event.dst]},"channel":{event.channel},"length":{event.length},'
            f'"cause":{quoted[event.cause]},"is_ack":{"true" if event.is_ack else "false"}}}\n'
        )
        self._trace.write(line)

    def _emit(
        self,
        kind: str,
        src: Nrf24Chip,
        dst: Nrf24Chip | None,
        channel: int,
        length: int,
        cause: str | None = None,
        is_ack: bool = False,
    ) -> None:
        event = Event(
            kind,
            self._now,
            src._node.name,
            None if dst is None else dst._node.name,
            channel,
            length,
            cause,
            is_ack,
        )
        for callback in self._subscribers:
            callback(event)

    # ----- engine internals (called by Nrf24Chip) -----

    # ----- what the air's delivery rules (sim_radio.air) leave to the engine -----

    def _jammed(self, channel: int, start_us: int, end_us: int) -> bool:
        jammers = self._jammers.get(channel) if self._jammers is not None else None
        if jammers:
            for schedule in jammers:
                if schedule.on_air(start_us, end_us):
                    return True
        return False

    def _carrier(self, channel: int, since_us: int, now_us: int, listener: Nrf24Chip) -> bool:
        """RPD: a node's carrier (the air's rule) or an interferer's since `since_us`."""
        if super()._carrier(channel, since_us, now_us, listener):
            return True
        return self._jammed(channel, since_us, now_us + 1)

    def _started(self, tx: Transmission) -> None:
        if self._subscribers:
            self._emit("tx_start", tx.src, tx.dst, tx.channel, len(tx.payload), None,
                       tx.ack_for is not None)

    def _ended(self, tx: Transmission) -> None:
        if self._jammers is not None and self._jammed(tx.channel, tx.start_us, tx.end_us):
            tx.jammed = True
        if self._subscribers:
            is_ack = tx.ack_for is not None
            length = len(tx.payload)
            self._emit("tx_end", tx.src, tx.dst, tx.channel, length, None, is_ack)
            if tx.collided:
                self._emit("collision", tx.src, tx.dst, tx.channel, length, None, is_ack)

    def _missed(self, tx: Transmission) -> None:
        if self._subscribers:
            for rx, cause in tx.misses:
                self._emit("dropped", tx.src, rx, tx.channel, len(tx.payload), cause)
            if tx.dst is None:
                self._emit("dropped", tx.src, None, tx.channel, len(tx.payload), "address")

    def _link_lost(self, a: Nrf24Chip, b: Nrf24Chip, channel: int) -> bool:
        ia, ib = a._node.index, b._node.index
        key = (ia, ib) if ia < ib else (ib, ia)
        try:
            link = self._links[key]
        except KeyError:
            link = self._links[key] = self._make_link(a._node, b._node)
        return link is not None and link.lost(self, channel)

    def _channel_state(self, model: ChannelLossModel, channel: int) -> ChannelState:
        """The state of `channel` under a time model: one per (spec, channel), whatever link
        asks, drawing from its own `random.Random(f"{seed}/{spec}/ch{channel}")`."""
        key = (model.spec, channel)
        state = self._channel_states.get(key)
        if state is None:
            rng = random.Random(f"{self.seed}/{model.spec}/ch{channel}")
            state = self._channel_states[key] = model.channel(rng)
        return state

    def _make_link(self, a: Node, b: Node) -> _Link | None:
        first, second = sorted((a.name, b.name))
        override = self._pair_loss.get((first, second))
        if override is not None:
            models = [override]
        else:
            models = [n.link for n in (a, b) if n.link is not None] or [self._default_loss]
        in_time = [m for m in models if isinstance(m, ChannelLossModel)]
        models = [m.fresh() for m in models if isinstance(m, LossModel) and not isinstance(m, NoLoss)]
        if not models and not in_time:
            return None
        return _Link(models, in_time, random.Random(f"{self.seed}/{first}/{second}"))

    def _drop_cause(self, tx: Transmission, rx: Nrf24Chip, epoch: int) -> str | None:
        cause = super()._drop_cause(tx, rx, epoch)
        if cause is None:
            if tx.jammed:
                return "interference"
            if self._link_lost(tx.src, rx, tx.channel):
                return "loss"
        return cause

    def _receive(self, tx: Transmission, rx: Nrf24Chip, pipe: int, epoch: int) -> None:
        observed = bool(self._subscribers)
        cause = self._drop_cause(tx, rx, epoch)
        payload = tx.payload
        later: list[Delivery] = []
        if cause is None and self._manipulator is not None:
            deliveries = self._manipulate(tx, rx, observed)
            if deliveries is not None:
                on_time = next((d for d in deliveries if d.delay_us == 0), None)
                later = [d for d in deliveries if d is not on_time]
                if on_time is None:
                    cause = "delayed" if later else "fault"
                elif on_time.crc_ok:
                    payload = on_time.payload
                else:
                    cause = "crc"
        if cause is None:
            cause = rx._accept(pipe, tx, payload)
        length = len(tx.payload)
        if observed:
            if cause is None:
                self._emit("delivered", tx.src, rx, tx.channel, length)
            elif cause != "delayed":
                self._emit("dropped", tx.src, rx, tx.channel, length, cause)
        for delivery in later:
            if delivery.crc_ok:
                self._push(
                    self._now + delivery.delay_us, self._late_delivery,
                    (tx, rx, pipe, delivery.payload),
                )
            elif observed:
                self._emit("dropped", tx.src, rx, tx.channel, length, "crc")

    def _manipulate(
        self, tx: Transmission, rx: Nrf24Chip, observed: bool
    ) -> list[Delivery] | None:
        packet = Packet(
            src=tx.src._node.name,
            dst=rx._node.name,
            channel=tx.channel,
            payload=tx.payload,
            t_us=self._now,
            is_ack=tx.ack_for is not None,
            pid=tx.pid,
        )
        deliveries = self._manipulator(packet)
        if deliveries is None:
            return None
        deliveries = list(deliveries)
        for delivery in deliveries:
            if not isinstance(delivery, Delivery):
                raise TypeError(
                    f"manipulator must return None or a list of Delivery, got {delivery!r}"
                )
        if observed and deliveries != [Delivery(tx.payload)]:
            self._emit("fault", tx.src, rx, tx.channel, len(tx.payload), None, packet.is_ack)
        return deliveries

    def _late_delivery(self, arg: tuple[Transmission, Nrf24Chip, int, bytes]) -> None:
        tx, rx, pipe, payload = arg
        observed = bool(self._subscribers)
        cause = "powered_off" if not rx._node._powered else rx._deliver_late(pipe, payload)
        if observed:
            kind = "delivered" if cause is None else "dropped"
            self._emit(kind, tx.src, rx, tx.channel, len(tx.payload), cause)

    def _end_ack(self, tx: Transmission) -> None:
        observed = bool(self._subscribers)
        ptx = tx.ack_for
        waiting = ptx._ack_inflight is tx and ptx._attempt == tx.ack_attempt
        if not waiting:
            if observed:
                self._emit("dropped", tx.src, ptx, tx.channel, len(tx.payload), "not_listening",
                           True)
            return
        cause = None
        if tx.collided:
            cause = "collision"
        elif tx.aborted:
            cause = "crc"
        elif tx.jammed:
            cause = "interference"
        elif self._link_lost(tx.src, ptx, tx.channel):
            cause = "loss"
        payload = tx.payload
        if cause is None and self._manipulator is not None:
            deliveries = self._manipulate(tx, ptx, observed)
            if deliveries is not None:
                if not deliveries:
                    cause = "fault"
                elif not deliveries[0].crc_ok:
                    cause = "crc"
                else:
                    payload = deliveries[0].payload
        if cause is None:
            if observed:
                self._emit("ack", tx.src, ptx, tx.channel, len(payload), None, True)
            ptx._ack_received(payload)
        else:
            if observed:
                self._emit("dropped", tx.src, ptx, tx.channel, len(tx.payload), cause, True)
            ptx._attempt_failed()

    def _note(self, kind: str, ptx: Nrf24Chip) -> None:
        """A PTX-side event ("retransmit", "max_rt") about its current packet."""
        if self._subscribers:
            owners = self._owners.get(ptx._tx_address)
            dst = next((rx for rx, _ in owners or () if rx is not ptx), None)
            self._emit(kind, ptx, dst, ptx._channel, len(ptx._payload))

    def _dropped_at(self, rx: Nrf24Chip, payload: bytes, cause: str) -> None:
        if self._subscribers:
            self._emit("dropped", rx, rx, rx._channel, len(payload), cause, True)
