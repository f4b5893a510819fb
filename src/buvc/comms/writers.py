"""Who wrote a sample: each DDS writer's GUID, and whether it carries this run's session.

A :class:`~buvc.comms.dds.DdsTransport` keeps one :class:`WriterTrust`. The GUID is the
middleware's, not the sample's, so a participant cannot write under another's; the
session token in a writer's USER_DATA marks the world of this run on plain DDS
(``docs/runtime.md``, "What plain DDS can promise"). Under ``--secure`` the permissions
decide instead and every writer that matched is trusted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from cyclonedds.sub import DataReader

from ._cyclone import matched_writers, writer_guid, writer_user_data

__all__ = ["WriterTrust", "cdr_id"]


@dataclass
class WriterTrust:
    """Per-writer facts, learnt once each while the writer is matched.

    ``session``: this run's token (``None``: every writer is trusted, as under
    ``--secure`` or without a session).
    """

    session: bytes | None
    _trusted: dict[int, bool] = field(default_factory=dict)
    _guids: dict[int, str] = field(default_factory=dict)

    def learn(self, reader: DataReader) -> None:
        """Note whether each writer matched now carries the session.

        Read while the writer is matched: a world's last ``kill`` may be taken after the
        world has left (its writer unmatched, its USER_DATA gone).
        """
        if self.session is None:
            return
        try:
            for handle in [h for h in matched_writers(reader) if h not in self._trusted]:
                data = writer_user_data(reader, handle)
                if data is not None:
                    self._trusted[handle] = data == self.session
        except Exception:  # noqa: BLE001 - unknown writers are asked again at their sample
            pass

    def trusted(self, reader: DataReader, info: Any) -> bool:
        """Whether a sample comes from a writer of this run's session."""
        if self.session is None:
            return True
        handle = int(info.publication_handle)
        if handle not in self._trusted:
            try:
                data = writer_user_data(reader, handle)
            except Exception:  # noqa: BLE001 - unknown: not trusted
                data = None
            if data is None:
                return False  # not matched (yet): ask again next time
            self._trusted[handle] = data == self.session
        return self._trusted[handle]

    def source(self, reader: DataReader, info: Any) -> str | None:
        """The writer GUID of a sample (hex), or ``None`` for a writer no longer known."""
        handle = int(info.publication_handle)
        guid = self._guids.get(handle)
        if guid is None:
            try:
                guid = writer_guid(reader, handle)
            except Exception:  # noqa: BLE001 - unknown writer: no source
                guid = None
            if guid is not None:
                self._guids[handle] = guid
        return guid


def cdr_id(data: bytes) -> int | None:
    """The leading ``int32 id`` of a plain-CDR sample (``None`` if it is too short): every
    buvc message but ``Control`` starts with it, after the 4-byte encapsulation header
    whose second byte tells the byte order.

    >>> from buvc.comms.messages import Pose
    >>> cdr_id(Pose(7, (1.0, 2.0)).to_idl().serialize()), cdr_id(bytes(2))
    (7, None)
    """
    if len(data) < 8:
        return None
    return int.from_bytes(data[4:8], "little" if data[1] & 1 else "big", signed=True)
