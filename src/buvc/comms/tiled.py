"""The DDS endpoints of one agent's tiles: a state writer per tile near the robot, a state
reader per tile within reach (the tiles themselves: :mod:`buvc.comms.tiles`).

Cyclone DDS does not change the QoS that affect matching (partitions) on an existing
entity, so a robot that changes tile needs new endpoints anyway; here each tile is its
own topic (``rt/<ns>/tiles/tile_<i>_<j>/state``, visible to ROS 2 tools), and endpoints
are made ahead of need (within ``hold``) and dropped late (beyond ``2 hold``).
:class:`TileEndpoints` is used by :class:`buvc.comms.dds.DdsTransport` (an agent with a
``tiling``); it owns no participant.
"""

from __future__ import annotations

from typing import Any

from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from .tiles import Tile, Tiling, tile_topic


class TileEndpoints:
    """The tile writers and readers of one participant, updated from the robot's position.

    Parameters
    ----------
    participant, waitset
        The participant the endpoints belong to, and the wait set their read conditions
        join (so that ``wait`` wakes up for any tile).
    idl_type, qos
        The state type and its QoS (the shared ``state`` topic's).
    tiling, namespace
        The run's tiles and topic namespace.
    """

    def __init__(
        self,
        participant: Any,
        waitset: Any,
        idl_type: Any,
        qos: Any,
        tiling: Tiling,
        namespace: str,
    ) -> None:
        self._participant = participant
        self._waitset = waitset
        self._type = idl_type
        self._qos = qos
        self.tiling = tiling
        self._namespace = namespace
        self._topics: dict[Tile, Topic] = {}
        self.writers: dict[Tile, DataWriter] = {}
        self.readers: dict[Tile, tuple[DataReader, Any]] = {}
        self.created = 0  # endpoints made since the start (each one a discovery)
        self.far = 0  # states taken whose position is not in a tile read
        self._at: tuple[float, float] | None = None

    def _topic(self, tile: Tile) -> Topic:
        topic = self._topics.get(tile)
        if topic is None:
            topic = Topic(self._participant, tile_topic(tile, self._namespace), self._type)
            self._topics[tile] = topic
        return topic

    def move(self, position: tuple[float, float]) -> None:
        """Make the endpoints a robot at ``position`` needs and drop those it no longer
        does (the readers', the writers' hysteresis: :class:`~buvc.comms.tiles.Tiling`)."""
        if self._at == position:
            return
        self._at = position
        t = self.tiling
        own = t.tile_of(position)
        want_w, keep_w = t.writer_tiles(position) | {own}, t.writer_tiles(position, True) | {own}
        for tile in want_w - set(self.writers):
            self.writers[tile] = DataWriter(self._participant, self._topic(tile), qos=self._qos)
            self.created += 1
        for tile in set(self.writers) - keep_w:
            del self.writers[tile]  # the last reference: DDS deletes the writer
        want_r, keep_r = t.reader_tiles(position), t.reader_tiles(position, True)
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        for tile in want_r - set(self.readers):
            reader = DataReader(self._participant, self._topic(tile), qos=self._qos)
            condition = ReadCondition(reader, mask)
            self._waitset.attach(condition)
            self.readers[tile] = (reader, condition)
            self.created += 1
        for tile in set(self.readers) - keep_r:
            _, condition = self.readers.pop(tile)
            self._waitset.detach(condition)
        # Topics are kept: the binding builds a topic's type information in Python each
        # time one is made (about 17 ms of CPU under load), more than a topic costs kept.

    def ready(self) -> list[DataReader]:
        """The readers with something to take (their read condition triggered), so that
        a poll does not call into DDS for each of some 45 empty tiles."""
        out = []
        for reader, condition in self.readers.values():
            try:
                if condition.triggered:
                    out.append(reader)
            except Exception:  # noqa: BLE001 - unknown: take from it, as before
                out.append(reader)
        return out

    def writer_for(self, position: tuple[float, float]) -> DataWriter:
        """The writer of the tile of ``position`` (made, with its neighbours, if needed)."""
        self.move(position)
        return self.writers[self.tiling.tile_of(position)]

    def note(self, position: tuple[float, float]) -> None:
        """Count a state taken at ``position`` if no tile read holds it (``far``)."""
        if self.tiling.tile_of(position) not in self.readers:
            self.far += 1

    def close(self) -> None:
        for _, condition in self.readers.values():
            try:
                self._waitset.detach(condition)
            except Exception:  # noqa: BLE001 - closing: the wait set may be gone already
                pass
        self.readers, self.writers, self._topics = {}, {}, {}
