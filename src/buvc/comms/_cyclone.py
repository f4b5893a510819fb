"""What the ``cyclonedds`` Python binding lacks, read from its C library through ctypes.

The project runs on two bindings: 11.0.1 from PyPI (no security plugins) and 0.10.2
built from source against Debian's Cyclone DDS (with them). 0.10.2 has no
``get_matched_subscriptions`` and no matched-publication data; 11.0.1's lists handles
in two calls that race with discovery. The C functions used here exist in both.
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

from cyclonedds.core import DDSException
from cyclonedds.pub import DataWriter

__all__ = ["matched_count", "matched_writers", "take_raw", "writer_user_data"]


class _MatchedStatus(ctypes.Structure):
    # dds_publication_matched_status_t and dds_subscription_matched_status_t (same layout).
    _fields_ = [
        ("total_count", ctypes.c_uint32),
        ("total_count_change", ctypes.c_int32),
        ("current_count", ctypes.c_uint32),
        ("current_count_change", ctypes.c_int32),
        ("last_handle", ctypes.c_int64),
    ]


class _Guid(ctypes.Structure):
    _fields_ = [("v", ctypes.c_uint8 * 16)]


class _Endpoint(ctypes.Structure):
    # The leading fields of dds_builtintopic_endpoint_t (the same in 0.10 and 11).
    _fields_ = [
        ("key", _Guid),
        ("participant_key", _Guid),
        ("participant_instance_handle", ctypes.c_uint64),
        ("topic_name", ctypes.c_char_p),
        ("type_name", ctypes.c_char_p),
        ("qos", ctypes.c_void_p),
    ]


@cache
def _lib() -> Any:
    """The Cyclone C library the binding loaded, with the prototypes used here."""
    from cyclonedds.internal import load_cyclonedds

    lib = load_cyclonedds()
    lib.dds_get_matched_publication_data.restype = ctypes.POINTER(_Endpoint)
    lib.dds_get_matched_publication_data.argtypes = [ctypes.c_int32, ctypes.c_uint64]
    lib.dds_qget_userdata.restype = ctypes.c_bool
    lib.dds_qget_userdata.argtypes = [
        ctypes.c_void_p,
        ctypes.POINTER(ctypes.c_void_p),
        ctypes.POINTER(ctypes.c_size_t),
    ]
    lib.dds_get_matched_publications.argtypes = [
        ctypes.c_int32,
        ctypes.POINTER(ctypes.c_uint64),
        ctypes.c_size_t,
    ]
    lib.dds_builtintopic_free_endpoint.argtypes = [ctypes.POINTER(_Endpoint)]
    lib.dds_free.argtypes = [ctypes.c_void_p]
    return lib


def matched_count(entity: Any) -> int:
    """Remote endpoints currently matched with a writer (readers) or a reader (writers).

    Raises
    ------
    DDSException
        If the entity is no longer valid.
    """
    status = _MatchedStatus()
    fn = (
        _lib().dds_get_publication_matched_status
        if isinstance(entity, DataWriter)
        else _lib().dds_get_subscription_matched_status
    )
    ret = fn(ctypes.c_int32(entity._ref), ctypes.byref(status))
    if ret < 0:
        raise DDSException(ret, f"reading the matched status of {entity!r}")
    return int(status.current_count)


def matched_writers(reader: Any) -> list[int]:
    """Instance handles of the remote writers currently matched with ``reader``.

    Raises
    ------
    DDSException
        If the reader is no longer valid.
    """
    size = 8
    while True:
        handles = (ctypes.c_uint64 * size)()
        ret = _lib().dds_get_matched_publications(ctypes.c_int32(reader._ref), handles, size)
        if ret < 0:
            raise DDSException(ret, f"listing the writers matched with {reader!r}")
        if ret <= size:
            return [int(h) for h in handles[:ret]]
        size = ret  # more than room for: ask again with enough


def writer_user_data(reader: Any, publication_handle: int) -> bytes | None:
    """The USER_DATA QoS of the remote writer ``publication_handle`` matched by ``reader``
    (``None`` if the writer is not, or no longer, matched)."""
    lib = _lib()
    ep = lib.dds_get_matched_publication_data(reader._ref, ctypes.c_uint64(publication_handle))
    if not ep:
        return None
    try:
        value, size = ctypes.c_void_p(), ctypes.c_size_t()
        if not ep.contents.qos or not lib.dds_qget_userdata(
            ep.contents.qos, ctypes.byref(value), ctypes.byref(size)
        ):
            return b""
        data = ctypes.string_at(value, size.value) if value.value else b""
        if value.value:
            lib.dds_free(value)
        return data
    finally:
        lib.dds_builtintopic_free_endpoint(ep)


def writer_guid(reader: Any, publication_handle: int) -> str | None:
    """The GUID (32 hex digits) of the remote writer ``publication_handle`` matched by
    ``reader`` (``None`` if it is not, or no longer, matched). Its first 24 digits are
    its participant's GUID prefix (DDS-RTPS: an endpoint's GUID is its participant's
    prefix and an entity id)."""
    lib = _lib()
    ep = lib.dds_get_matched_publication_data(reader._ref, ctypes.c_uint64(publication_handle))
    if not ep:
        return None
    try:
        return bytes(ep.contents.key.v).hex()
    finally:
        lib.dds_builtintopic_free_endpoint(ep)


def take_raw(reader: Any, n: int) -> list[tuple[bytes, Any]] | int:
    """Up to ``n`` samples of ``reader`` as ``(CDR bytes, sample info)``, undecoded (so one
    malformed sample cannot take the others with it); an ``int`` is a DDS error code."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    try:
        return ddspy_take(reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, n)
    except TypeError:  # 0.10.2: no mask argument
        return ddspy_take(reader._ref, n)
