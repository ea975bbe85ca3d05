"""Cyclone DDS transport: the LCM messages as ROS 2-style IDL samples.

``open_transport("dds://?domain=0")``. The nodes see exactly the bytes they
would over LCM: a publish decodes the LCM payload (strictly, as a node does)
and writes its IDL twin (``dds_types``); a sample received is turned back into
its LCM encoding, byte for byte. Names: ``DIRAC_Z4_DB_UPDATE`` is the topic
``rt/dirac/zone_4/db_update`` of type ``dirac_msgs::msg::dds_::AgentState_``;
channels outside the protocol (the sim HAL's ``DIRAC_HAL_CMD`` ...) travel as
opaque bytes on ``rt/dirac/raw/<channel>``.

URL: ``dds://?domain=N&config=loopback|env&late_ms=T``. ``loopback`` (the default) is a
built-in configuration for one host: 127.0.0.1 only, no multicast, unicast
discovery of peers on 127.0.0.1, participant index auto up to 120 (a fleet of
100 processes plus world, controller, launcher). ``env`` leaves Cyclone to
``CYCLONEDDS_URI`` (a real network).

QoS per message kind (the same on writers and readers; keyless topics, so a
reader's depth is shared by all its writers: fan-in topics get deep ones).
Durability is volatile, as with LCM (a late joiner asks: JOIN), unless
``late_ms`` > 0: then the reliable kinds are transient-local with a lifespan
of T ms, so a reader that matches a writer up to T ms after a write (discovery
at start-up, a zone entered) still gets it, and nothing older. Every process
of a fleet must use the same setting (a transient-local reader does not match
a volatile writer).

    kind                      reliability  depth  why
    GLOBAL_TICK               reliable         8  a lost tick stalls the round until a retransmit
    DB_UPDATE                 reliable       256  every member's state is needed to close the round; fan-in
    SNAPSHOT                  reliable         8  members cannot act without it; one writer
    STATE_ACK                 reliable       256  the leader waits for every ack; fan-in
    TICK_ACK                  reliable       256  the next round waits for them; fan-in
    ROUND_DONE                reliable        32  neighbours' clocks wait for it
    JOIN                      reliable        64  a joiner is idle until answered
    RESYNC                    reliable        16  the joiner's state; large
    RECOVER_STATE             reliable       256  a recovering leader's fan-in of members' snapshots; large
    HEARTBEAT                 best_effort     64  periodic: the next one replaces a lost one
    MANDATE                   reliable        16  a lost mandate wastes a balancing period
    JOBS                      reliable       256  a burst of jobs at start (per zone: its leader, the super-leader)
    DIRAC_JOB_ACK             reliable       256  the controller's records
    DIRAC_JOB_DONE            reliable       256  the controller's records
    DIRAC_ASSIGNMENTS         reliable       256  the controller's records
    DIRAC_SUPER_HEARTBEAT     best_effort     64  periodic
    DIRAC_ZONE_SUMMARY        best_effort     64  periodic; a retransmitted one would be stale
    DIRAC_MANDATE_ACK         best_effort     16  a lost one: the mandate's next copy is acked
    LEASE                     reliable        64  still valid when late (stamped); a lost one can stop a zone
    LEADER                    reliable        32  a zone without its leader stalls
    DIRAC_ELECTION            reliable       256  fan-in of candidacies
    DIRAC_SUPER_VOTE_REQUEST  reliable        64  an election round waits for it
    DIRAC_SUPER_VOTE          reliable       256  fan-in of votes
    RAW                       reliable       256  HAL commands and feedback: a lost command stalls a step

Samples are packed and unpacked by ``dds_cdr`` (the same bytes as
cyclonedds' serializer, a few times faster). Cyclone has no descriptor to ``select`` on: a reader thread waits on a
WaitSet, converts what arrives and queues it, and writes a byte to a
self-pipe whose read end is :meth:`fileno`. Dropped and counted (never
raised): a publish whose payload is not a valid message of its channel
(``publish_payload``) or whose channel no topic can carry (``publish_channel``),
a sample that does not map back to a valid LCM message (``payload``).

Discovery takes a moment (milliseconds on loopback, longer with many
processes starting at once): what a writer sends before the reader has matched
it (both ways: ``readers_matched`` on the writer's side, ``writers_matched`` on
the reader's) is not delivered to that reader, as a datagram sent before an
LCM subscription is not. ``advertise`` creates a writer ahead of time.
"""

from __future__ import annotations

import os
import select
import threading
from collections import deque
from typing import ClassVar
from urllib.parse import parse_qsl, urlsplit

from cyclonedds._clayer import ddspy_take, ddspy_write
from cyclonedds.core import GuardCondition, Qos, ReadCondition, SampleState, ViewState, InstanceState, Policy, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ..protocol.wire import DecodeError
from .base import Received, Transport, TransportError
from .dds_cdr import from_cdr, to_cdr
from .dds_types import MappingError, Route, channel_of, route

# kind -> (reliable, depth): the table of the module docstring (a test compares them)
PROFILE: dict[str, tuple[bool, int]] = {
    "GLOBAL_TICK": (True, 8), "DB_UPDATE": (True, 256), "SNAPSHOT": (True, 8),
    "STATE_ACK": (True, 256), "TICK_ACK": (True, 256), "ROUND_DONE": (True, 32),
    "JOIN": (True, 64), "RESYNC": (True, 16), "RECOVER_STATE": (True, 256),
    "HEARTBEAT": (False, 64), "MANDATE": (True, 16),
    "JOBS": (True, 256), "DIRAC_JOB_ACK": (True, 256), "DIRAC_JOB_DONE": (True, 256),
    "DIRAC_ASSIGNMENTS": (True, 256), "DIRAC_SUPER_HEARTBEAT": (False, 64),
    "DIRAC_ZONE_SUMMARY": (False, 64), "DIRAC_MANDATE_ACK": (False, 16), "LEASE": (True, 64), "LEADER": (True, 32),
    "DIRAC_ELECTION": (True, 256), "DIRAC_SUPER_VOTE_REQUEST": (True, 64), "DIRAC_SUPER_VOTE": (True, 256),
    "RAW": (True, 256),
}

LOOPBACK_CONFIG = """<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface address="127.0.0.1" multicast="false"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>120</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
  </Discovery>
</Domain></CycloneDDS>"""

_QUEUE_MAX = 1 << 17  # samples waiting for receive(); past it they are dropped ("overflow")
_TAKE_MAX = 256
_ANY = SampleState.Any | ViewState.Any | InstanceState.Any
_domains: dict[int, tuple[str, Domain | None]] = {}  # one Domain per id and process
_domains_lock = threading.Lock()


def qos(kind: str, late_ms: int = 0) -> Qos:
    """The kind's QoS; ``late_ms`` > 0 makes the reliable kinds transient-local with
    that lifespan: a reader matched up to ``late_ms`` after a write still gets it."""
    reliable, depth = PROFILE[kind]
    if not reliable:
        return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(depth), Policy.Durability.Volatile)
    policies = [Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(depth)]
    if late_ms <= 0:
        return Qos(*policies, Policy.Durability.Volatile)
    return Qos(*policies, Policy.Durability.TransientLocal, Policy.Lifespan(duration(milliseconds=late_ms)),
               Policy.DurabilityService(cleanup_delay=0, history=Policy.History.KeepLast(depth),
                                        max_samples=-1, max_instances=-1, max_samples_per_instance=-1))


def parse_url(url: str) -> tuple[int, str, int]:
    """'dds://?domain=3' -> (3, 'loopback', 0): domain, config, late_ms."""
    parts = urlsplit(url)
    if parts.scheme != "dds" or parts.netloc or parts.path not in ("", "/"):
        raise TransportError(f"bad DDS URL {url!r} (expected dds://?domain=N&config=loopback|env)")
    opts = dict(parse_qsl(parts.query, keep_blank_values=True))
    unknown = set(opts) - {"domain", "config", "late_ms"}
    if unknown:
        raise TransportError(f"{url!r}: unknown option(s) {', '.join(sorted(unknown))}")
    domain, config, late = opts.get("domain", "0"), opts.get("config", "loopback"), opts.get("late_ms", "0")
    if not domain.isdigit() or not 0 <= int(domain) <= 232:
        raise TransportError(f"{url!r}: domain must be 0..232")
    if config not in ("loopback", "env"):
        raise TransportError(f"{url!r}: config must be loopback or env")
    if not late.isdigit():
        raise TransportError(f"{url!r}: late_ms must be a whole number of milliseconds")
    return int(domain), config, int(late)


def _domain(domain_id: int, config: str) -> None:
    with _domains_lock:
        known = _domains.get(domain_id)
        if known is None:
            dom = Domain(domain_id, LOOPBACK_CONFIG) if config == "loopback" else None
            _domains[domain_id] = (config, dom)
        elif known[0] != config:
            raise TransportError(f"DDS domain {domain_id} is already open here with config={known[0]}")


class DdsTransport(Transport):
    scheme: ClassVar[tuple[str, ...]] = ("dds",)

    def __init__(self, url: str = "dds://") -> None:
        super().__init__(url)
        domain_id, config, self._late_ms = parse_url(url)
        _domain(domain_id, config)
        self._dp = DomainParticipant(domain_id)
        self._topics: dict[str, Topic] = {}
        self._writers: dict[str, tuple[DataWriter, Route]] = {}
        self._readers: dict[str, tuple[DataReader, ReadCondition, Route]] = {}
        self._queue: deque[Received] = deque()
        self._lock = threading.Lock()
        self._ws = WaitSet(self._dp)
        self._wake = GuardCondition(self._dp)
        self._ws.attach(self._wake)
        self._rfd, self._wfd = os.pipe()
        os.set_blocking(self._rfd, False)
        os.set_blocking(self._wfd, False)
        self._closed = False
        self._thread = threading.Thread(target=self._pump, name="dds-reader", daemon=True)
        self._thread.start()

    # -- publishing
    def publish(self, channel: str, data: bytes) -> None:
        try:
            writer, r = self._writer(channel)
        except MappingError:
            self._drop("publish_channel")
            return
        try:
            cdr = to_cdr(r, data)
        except (DecodeError, MappingError):
            self._drop("publish_payload")
            return
        if ddspy_write(writer._ref, cdr) < 0:  # the CDR made here: see dds_cdr
            self._drop("publish_error")
            return
        self.stats.published += 1
        self.stats.sent[channel] += 1

    def advertise(self, channel: str) -> None:
        """Create the channel's writer now, so that discovery is done by the first publish."""
        self._writer(channel)

    def readers_matched(self, channel: str) -> int:
        """How many readers (anywhere, this process included) the channel's writer has matched."""
        writer, _ = self._writer(channel)
        return writer.get_publication_matched_status().current_count

    def writers_matched(self, channel: str) -> int:
        """How many writers the channel's reader has matched (0 when not subscribed). A
        sample reaches a reader only once *both* sides have matched (discovery is
        not symmetric in time)."""
        hit = self._readers.get(channel)
        return hit[0].get_subscription_matched_status().current_count if hit else 0

    def _writer(self, channel: str) -> tuple[DataWriter, Route]:
        hit = self._writers.get(channel)
        if hit is None:
            self._check_open()
            r = route(channel)
            hit = self._writers[channel] = (DataWriter(self._dp, self._topic(r), qos(r.kind, self._late_ms)), r)
        return hit

    def _topic(self, r: Route) -> Topic:
        top = self._topics.get(r.topic)
        if top is None:
            top = self._topics[r.topic] = Topic(self._dp, r.topic, r.idl, qos=qos(r.kind, self._late_ms))
        return top

    # -- subscribing
    def subscribe(self, channel: str) -> None:
        if channel in self._readers:
            return
        self._check_open()
        try:
            r = route(channel)
        except MappingError as e:
            raise TransportError(str(e)) from None
        reader = DataReader(self._dp, self._topic(r), qos(r.kind, self._late_ms))
        cond = ReadCondition(reader, _ANY)
        with self._lock:
            self._readers[channel] = (reader, cond, r)
            self._ws.attach(cond)

    def unsubscribe(self, channel: str) -> None:
        with self._lock:
            self._drop_reader(channel)

    def _drop_reader(self, channel: str) -> None:
        """Delete the channel's reader now (with the lock held: the thread no longer sees it)."""
        hit = self._readers.pop(channel, None)
        if hit is None:
            return
        reader, cond, _ = hit
        self._ws.detach(cond)
        cond.__del__()
        reader.__del__()

    # -- receiving
    def fileno(self) -> int:
        return self._rfd

    def receive(self, timeout_s: float = 0.0) -> list[Received]:
        if not self._queue and timeout_s > 0 and not self._closed:
            select.select([self._rfd], [], [], timeout_s)
        try:  # drain before taking: a byte written after this marks data still queued
            while os.read(self._rfd, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        with self._lock:
            got = [m for m in self._queue if m.channel in self._readers]
            self._queue.clear()
        return self.stats.count(got)

    def _pump(self) -> None:
        while not self._closed:
            try:
                self._ws.wait(duration(milliseconds=500))
                if self._closed:
                    return
                self._wake.set(False)
                with self._lock:
                    n = sum(self._take(ch, reader, cond, r) for ch, (reader, cond, r) in self._readers.items())
            except Exception:  # a DDS call failing must not silently end the reception
                self.stats.dropped["dds_error"] += 1
                continue
            if n:
                try:
                    os.write(self._wfd, b"x")
                except BlockingIOError:
                    pass  # the pipe is full: it is readable anyway

    def _take(self, channel: str, reader: DataReader, cond: ReadCondition, r: Route) -> int:
        """Queue what ``reader`` holds (called with the lock held); how many were queued."""
        if not cond.triggered:
            return 0
        n = 0
        while True:
            got = ddspy_take(reader._ref, _ANY, _TAKE_MAX)
            if isinstance(got, int) or not got:
                return n
            for data, info in got:
                if not info.valid_data:
                    continue  # a writer went away: no payload
                try:
                    payload = from_cdr(r, data)
                except Exception:  # a CDR body that is not of this type, or maps back to no LCM message
                    self.stats.dropped["payload"] += 1
                    continue
                if len(self._queue) >= _QUEUE_MAX:
                    self.stats.dropped["overflow"] += 1
                    continue
                self._queue.append(Received(channel, payload))
                n += 1
            if len(got) < _TAKE_MAX:
                return n

    # -- the rest
    def _drop(self, reason: str) -> None:
        with self._lock:
            self.stats.dropped[reason] += 1

    def _check_open(self) -> None:
        if self._closed:
            raise TransportError("DDS transport is closed")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._wake.set(True)
        self._thread.join(timeout=5)
        with self._lock:
            for channel in list(self._readers):
                self._drop_reader(channel)
            entities = [w for w, _ in self._writers.values()] + list(self._topics.values())
            self._writers.clear()
            self._topics.clear()
            self._queue.clear()
        self._ws.detach(self._wake)
        for e in (*entities, self._wake, self._ws, self._dp):  # children first, now rather than at GC
            e.__del__()
        os.close(self._rfd)
        os.close(self._wfd)


__all__ = ["DdsTransport", "PROFILE", "LOOPBACK_CONFIG", "channel_of", "parse_url", "qos", "route"]
