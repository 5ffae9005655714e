"""The DDS side of ``cm-deploy --dds`` and ``cm-deploy-sim --dds``: one Cyclone DDS domain on
one network interface (``lo`` for a twin on the same machine; the robot's port, e.g.
``enp3s0``, for the G1), a writer and a reader per topic, and every failure of Cyclone as one
``DeployLinkError`` line.

Each reader keeps up to ``HISTORY`` samples, so ``take_all`` sees every message that arrived
since the last call (the loss and order counters of ``LinkStats`` count them all)."""

from __future__ import annotations

import socket
from dataclasses import dataclass
from typing import Any

from contactmimic.errors import ContactMimicError

HISTORY = 256


class DeployLinkError(ContactMimicError):
    """The DDS link could not be set up, or the other side went silent."""


def _cyclonedds() -> Any:
    try:
        import cyclonedds.core
        import cyclonedds.domain
        import cyclonedds.pub
        import cyclonedds.sub
        import cyclonedds.topic
    except ImportError as exc:
        raise DeployLinkError(
            "the DDS link needs Eclipse Cyclone DDS's Python binding; pip install "
            "'contactmimic[deploy]' (or pip install cyclonedds)") from exc
    return cyclonedds


def check_interface(name: str) -> None:
    """One line when the machine has no network interface ``name``."""
    names = [n for _, n in socket.if_nameindex()]
    if name not in names:
        raise DeployLinkError(f"no network interface '{name}' on this machine (it has "
                              f"{', '.join(names)}); pass --interface with one of them")


def domain_config(interface: str) -> str:
    """Cyclone's XML configuration: the given interface only (multicast where it has it:
    on ``lo`` discovery goes by unicast to the local participants)."""
    return (
        "<CycloneDDS><Domain id=\"any\"><General><Interfaces>"
        f"<NetworkInterface name=\"{interface}\" priority=\"default\" multicast=\"default\"/>"
        "</Interfaces></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32"
        "</MaxAutoParticipantIndex><Peers><Peer address=\"localhost\"/></Peers></Discovery>"
        "</Domain></CycloneDDS>"
        if interface == "lo" else
        "<CycloneDDS><Domain id=\"any\"><General><Interfaces>"
        f"<NetworkInterface name=\"{interface}\" priority=\"default\" multicast=\"default\"/>"
        "</Interfaces></General></Domain></CycloneDDS>")


@dataclass
class LinkStats:
    """What a reader saw: messages, CRC failures, and by their sequence numbers (the state's
    ``tick``, the command's ``reserve[0]``) those missing and those out of order."""

    received: int = 0
    crc_errors: int = 0
    lost: int = 0
    out_of_order: int = 0
    last_seq: int | None = None

    def count(self, seq: int, step: int = 1) -> None:
        self.received += 1
        if self.last_seq is not None:
            if seq <= self.last_seq:
                self.out_of_order += 1
                return
            self.lost += max(0, (seq - self.last_seq) // step - 1)
        self.last_seq = seq

    def as_dict(self) -> dict[str, int]:
        return {"received": self.received, "crc_errors": self.crc_errors, "lost": self.lost,
                "out_of_order": self.out_of_order}


class DdsLink:
    """A participant in ``domain_id`` on ``interface`` with a writer of ``write_type`` on
    ``write_topic`` and a reader of ``read_type`` on ``read_topic`` (reliable, XCDR1, as
    Unitree's SDK)."""

    def __init__(self, interface: str, domain_id: int, write_topic: str, write_type: type,
                 read_topic: str, read_type: type) -> None:
        if not 0 <= domain_id <= 232:
            raise DeployLinkError(f"--domain-id {domain_id} is not a DDS domain (0 to 232)")
        check_interface(interface)
        dds = _cyclonedds()
        Policy, Qos = dds.core.Policy, dds.core.Qos
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=0),
                  Policy.History.KeepLast(HISTORY),
                  Policy.DataRepresentation(use_cdrv0_representation=True))
        try:
            self.domain = dds.domain.Domain(domain_id, domain_config(interface))
            self.participant = dds.domain.DomainParticipant(domain_id)
            self.writer = dds.pub.DataWriter(
                self.participant, dds.topic.Topic(self.participant, write_topic, write_type),
                qos=qos)
            self.reader = dds.sub.DataReader(
                self.participant, dds.topic.Topic(self.participant, read_topic, read_type),
                qos=qos)
        except dds.core.DDSException as exc:
            raise DeployLinkError(
                f"Cyclone DDS could not start on interface '{interface}', domain {domain_id} "
                f"({str(exc).splitlines()[0]})") from exc
        self.exception = dds.core.DDSException
        self.read_type = read_type

    def write(self, sample: object) -> None:
        try:
            self.writer.write(sample)
        except self.exception as exc:
            raise DeployLinkError(f"DDS write failed ({str(exc).splitlines()[0]})") from exc

    def flush(self, timeout_s: float = 0.5) -> bool:
        """Wait until the readers acknowledged everything written (or ``timeout_s``): the
        last commands of a run reach the robot before the process ends."""
        try:
            return bool(self.writer.wait_for_acks(int(timeout_s * 1e9)))
        except self.exception:
            return False

    def take_all(self) -> list[Any]:
        """Every sample that arrived since the last call, oldest first (not the notices of
        a writer that left)."""
        try:
            return [s for s in self.reader.take(N=HISTORY) if isinstance(s, self.read_type)]
        except self.exception as exc:
            raise DeployLinkError(f"DDS read failed ({str(exc).splitlines()[0]})") from exc

    def matched_readers(self) -> int:
        """Readers of our topic that the writer has discovered."""
        try:
            return len(self.writer.get_matched_subscriptions())
        except Exception:  # older bindings: not known
            return -1
