# portable: the engine's base air; it keeps the MicroPython rules like the chip and the bus
"""The air for register-level chips (sim_radio.chip): the part of the engine a chip talks to.

sim_radio.engine's Simulator is an `Air` with loss models, fault injection and observation, and
its Node an `AirNode`. (It is portable because it once ran inside MicroPython for the image heap
runs; those now co-simulate over a pipe, tools/heap.py, with the whole simulation in CPython.)
`Air` is: integer-microsecond time (`_now`) and an event queue (`_push`), and
the channel: a packet reaches every chip that has an enabled pipe at its address, listens on its
channel, has settled into RX before the packet started, stayed in RX for its whole length and
uses the sender's data rate, address width and CRC length; two transmissions that overlap on a
channel are lost at every receiver; ACKs reach the PTX that waits for them. `AirNode` is a node
as sim_radio.bus needs it (MCU time spent per SPI byte, transaction and pin write) with a
`clock` and a one-shot `timer` (docs/radio_interface.md), and the project's driver on demand.

Deliberately not here (the engine has them): loss models, fault injection, power switching,
observers and traces. It keeps no log: what happened is a handful of counters (`counts`).
"""

from heapq import heappop, heappush
from math import ceil

from drivers.nrf24l01 import NRF24L01
from protocol.compat import const, ticks_add, ticks_diff
from sim_radio.bus import Pin, SpiBus
from sim_radio.chip import RX, Nrf24Chip

# ticks_us() wraps like the MCU's; the mask is computed once (the unix port's period, 2**62,
# is a big integer and would allocate on every call).
_TICKS_MASK = ticks_add(0, -1)
RECENT_PER_CHANNEL = const(4)  # a PRX's own ACKs interleave with its peers' packets


class Transmission:
    """One packet on air (an ACK when `ack_for` is the waiting PTX): the fields a chip reads."""

    jammed = False  # set on the instance when it overlapped an interferer (the engine's)

    def __init__(self, src, payload, address, channel, no_ack, ack_for, start_us, end_us):
        self.src = src
        self.payload = payload
        self.address = address
        self.channel = channel
        self.pid = src._pid
        self.no_ack = no_ack
        self.ack_for = ack_for
        self.ack_attempt = 0
        self.start_us = start_us
        self.end_us = end_us
        self.collided = False
        self.aborted = False
        self.receivers = []  # (chip, pipe, rx_epoch) that heard its start
        self.misses = []  # (chip, cause): owners of its address that could not hear it
        self.dst = ack_for  # the first owner of its address (the PTX for an ACK)
        self.dpl = bool(payload) if ack_for is not None else src._sends_dpl()


class Periodic:
    """A callback repeated every `period_us` by `every`; `cancel()` stops it.

    Call k happens at exactly `start_us + k * period_us` (integer microseconds, no drift). Each
    call is put on the queue when the previous one has run, as a self-rescheduling callback
    would do it, so at an instant it shares with other events it runs after the events scheduled
    before that and before the events scheduled after it."""

    def __init__(self, air, period_us, start_us, callback):
        self._air = air
        self.period_us = period_us
        self.start_us = start_us
        self.callback = callback
        self.calls = 0
        self._active = True

    @property
    def active(self):
        return self._active

    @property
    def next_us(self):
        """When the next call happens (None once cancelled); inside the callback, the next one."""
        if not self._active:
            return None
        return self.start_us + self.calls * self.period_us

    def cancel(self):
        """No further calls (also from inside the callback). Cancelling twice is harmless."""
        self._active = False

    def _fire(self):
        if not self._active:
            return
        self.calls += 1
        self.callback()
        if self._active:
            self._air._push(self.start_us + self.calls * self.period_us, Periodic._fire, self)

    def __repr__(self):
        state = f"next={self.next_us}" if self._active else "cancelled"
        return f"<Periodic every {self.period_us} us from {self.start_us}, {self.calls} calls, {state}>"


class Air:
    """Time, the event queue and one 2.4 GHz band shared by the chips of its nodes.

    The delivery rules live here once; sim_radio.engine.Simulator extends them with loss models,
    fault injection and observation by overriding `_receive`, `_end_ack` and the hooks
    `_started`, `_ended` and `_missed` (here they only count)."""

    def __init__(self):
        self._now = 0
        self._heap = []
        self._seq = 0
        self._until_us = 0  # the end of the running run_until
        self._owners = {}  # address -> [(chip, pipe)]
        self._on_air = {}  # channel -> transmissions not yet ended
        self._recent = {}  # channel -> its last RECENT_PER_CHANNEL transmissions (RPD)
        self.events_processed = 0
        self.counts = {}  # "delivered", "dropped:<cause>", "retransmit", "max_rt", ...

    # ----- time -----

    @property
    def now_us(self):
        return self._now

    def _push(self, t_us, fn, arg):
        self._seq += 1
        heappush(self._heap, (t_us, self._seq, fn, arg))

    def every(self, period_us, callback, start_us):
        periodic = Periodic(self, period_us, start_us, callback)
        self._push(start_us, Periodic._fire, periodic)
        return periodic

    def run_until(self, t_us):
        """Process every event at or before `t_us`; afterwards `now_us == t_us`."""
        self._until_us = t_us
        heap = self._heap
        count = 0
        while heap and heap[0][0] <= t_us:
            t, _, fn, arg = heappop(heap)
            self._now = t
            fn(arg)
            count += 1
        self.events_processed += count
        self._now = t_us

    def _count(self, key):
        counts = self.counts
        counts[key] = counts.get(key, 0) + 1

    # ----- the chip's side (sim_radio.chip calls these) -----

    def _pipes_changed(self, chip):
        """Register `chip` under each distinct address of its enabled pipes (lowest pipe wins,
        as in the chip's address match)."""
        owners = self._owners
        for address in list(owners):
            entries = [entry for entry in owners[address] if entry[0] is not chip]
            if entries:
                owners[address] = entries
            else:
                del owners[address]
        found = {}
        for pipe, address in chip.rx_addresses():
            if address not in found:
                found[address] = pipe
        for address in found:
            owners.setdefault(address, []).append((chip, found[address]))

    def _carrier(self, channel, since_us, now_us, listener):
        """Someone other than `listener` has been on air on `channel` since `since_us` (the
        newest such transmission decides: it is the latest to end)."""
        recent = self._recent.get(channel)
        if recent:
            for i in range(len(recent) - 1, -1, -1):
                tx = recent[i]
                if tx.src is not listener:
                    return tx.end_us > since_us and tx.start_us <= now_us
        return False

    def _start_transmission(self, chip, payload, address, no_ack, ack_for, air_us=None):
        """`chip` starts sending (an ACK to `ack_for`, or a packet to `address`). `air_us`: the
        packet's whole microseconds on air, if not the chip's table's."""
        now = self._now
        channel = chip._channel
        if air_us is None:
            air_us = chip._air[len(payload)]
        tx = Transmission(chip, payload, address, channel, no_ack, ack_for, now, now + air_us)
        on_air = self._on_air.get(channel)
        if on_air is None:
            on_air = self._on_air[channel] = []
        for other in on_air:
            if other.end_us > now:
                other.collided = True
                tx.collided = True
        on_air.append(tx)
        recent = self._recent.get(channel)
        if recent is None:
            recent = self._recent[channel] = []
        recent.append(tx)
        if len(recent) > RECENT_PER_CHANNEL:
            recent.pop(0)
        if ack_for is None:
            owners = self._owners.get(address)
            if owners:
                key = chip._air_key
                for rx, pipe in owners:
                    if rx is chip:
                        continue
                    if tx.dst is None:
                        tx.dst = rx
                    if (rx._state == RX and rx._channel == channel and rx._rx_since_us <= now
                            and rx._node._powered and rx._air_key == key):
                        tx.receivers.append((rx, pipe, rx._rx_epoch))
                    elif not rx._node._powered:
                        tx.misses.append((rx, "powered_off"))
                    elif rx._channel != channel:
                        tx.misses.append((rx, "channel"))
                    elif rx._state != RX or rx._rx_since_us > now:
                        tx.misses.append((rx, "not_listening"))
                    else:
                        tx.misses.append((rx, "format"))
        self._push(tx.end_us, self._end_transmission, tx)
        self._started(tx)
        return tx

    def _end_transmission(self, tx):
        self._on_air[tx.channel].remove(tx)
        src = tx.src
        still_sending = src._on_air is tx  # not flushed or cut off meanwhile
        if still_sending:
            src._on_air = None
        self._ended(tx)
        if tx.ack_for is not None:
            self._end_ack(tx)
            return
        for rx, pipe, epoch in tx.receivers:
            self._receive(tx, rx, pipe, epoch)
        self._missed(tx)
        if still_sending:
            src._tx_finished(tx)

    def _drop_cause(self, tx, rx, epoch):
        """Why a receiver that heard the packet's start does not get it, or None."""
        if not rx._node._powered:
            return "powered_off"
        if rx._rx_epoch != epoch:
            return "not_listening"
        if tx.collided:
            return "collision"
        if tx.aborted:
            return "crc"
        return None

    def _receive(self, tx, rx, pipe, epoch):
        cause = self._drop_cause(tx, rx, epoch)
        if cause is None:
            cause = rx._accept(pipe, tx, tx.payload)
        self._count("delivered" if cause is None else "dropped:" + cause)

    def _end_ack(self, tx):
        ptx = tx.ack_for
        if ptx._ack_inflight is not tx or ptx._attempt != tx.ack_attempt:
            self._count("dropped:ack_not_listening")
            return
        if tx.collided or tx.aborted:
            self._count("dropped:ack_collision" if tx.collided else "dropped:ack_crc")
            ptx._attempt_failed()
            return
        self._count("ack")
        ptx._ack_received(tx.payload)

    # hooks: what happened (the engine turns them into events)
    def _started(self, tx):
        pass

    def _ended(self, tx):
        pass

    def _missed(self, tx):
        for _, cause in tx.misses:
            self._count("dropped:" + cause)
        if tx.dst is None:
            self._count("dropped:address")

    def _note(self, kind, ptx):
        self._count(kind)

    def _dropped_at(self, rx, payload, cause):
        self._count("dropped:" + cause)


class Clock:
    """`ticks_us()`: the air's time plus what the node's radio calls have cost so far in this
    callback (wrapped like MicroPython's ticks); `now_us`: the air's time."""

    def __init__(self, air, node):
        self._air = air
        self._node = node

    @property
    def now_us(self):
        return self._air._now

    def ticks_us(self):
        now = self._air._now
        cursor = self._node.cursor_us
        return (ceil(cursor) if cursor > now else now) & _TICKS_MASK


class Timer:
    """One-shot: `call_at(ticks, callback)` replaces any pending deadline; `cancel()`."""

    def __init__(self, air, node):
        self._air = air
        self._node = node
        self._gen = 0
        self._callback = None

    def call_at(self, ticks, callback):
        air = self._air
        now = air._now
        delay = ticks_diff(ticks, now & _TICKS_MASK)
        self._gen += 1
        self._callback = callback
        air._push(now + delay if delay > 0 else now, self._fire, self._gen)

    def cancel(self):
        self._gen += 1
        self._callback = None

    @property
    def pending(self):
        return self._callback is not None

    def _fire(self, gen):
        if gen != self._gen or not self._node._powered:
            return
        callback = self._callback
        self._callback = None
        callback()


class AirNode:
    """A device on the air: MCU time (`spend`, `cursor_us`), its chip on `spi` with `ce_pin`,
    `csn_pin`, `irq_pin`, a `clock` and a `timer`. The costs are plain numbers (a profile's
    spi_clock_hz, spi_transaction_overhead_us, gpio_write_us, mcu_processing_us, mcu_tx_us,
    irq_latency_us, power_up_us; basestation.profiles owns their values)."""

    def __init__(self, air, name, spi_clock_hz=8_000_000, spi_transaction_us=1.0,
                 gpio_write_us=0.5, mcu_rx_us=20.0, mcu_tx_us=0.0, irq_latency_us=5,
                 power_up_us=1500):
        self.name = name
        self._air = air
        self._powered = True
        self._gen = 0
        self._sync = None
        self.cursor_us = 0.0
        self.us_per_byte = 8e6 / spi_clock_hz
        self.spi_transaction_us = spi_transaction_us
        self.gpio_write_us = gpio_write_us
        self.mcu_rx_us = mcu_rx_us
        self.mcu_tx_us = mcu_tx_us
        self.irq_latency_us = irq_latency_us
        self.clock = Clock(air, self)
        self.timer = Timer(air, self)
        self.chip = Nrf24Chip(air, self, power_up_us)
        self.spi = SpiBus(self)
        self.ce_pin = Pin(self, "ce")
        self.csn_pin = Pin(self, "csn")
        self.irq_pin = Pin(self, "irq")

    @property
    def powered(self):
        return self._powered

    def spend(self, cost_us):
        """Charge `cost_us` of MCU time from now (or from where this callback has got to)."""
        now = self._air._now
        t = self.cursor_us
        if t < now:
            t = now
        t += cost_us
        self.cursor_us = t
        return t

    def driver(self, **settings):
        """The project's driver on this node's chip (settings: NRF24L01's keywords)."""
        return NRF24L01(self.spi, self.csn_pin, self.ce_pin, self.irq_pin, **settings)
