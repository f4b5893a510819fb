"""Which Cyclone DDS configuration and domain a buvc participant uses.

The built-in configurations (``local``: loopback only; ``robots``: a team on Wi-Fi without
multicast, ``docs/dds.md``), the domain ids tests derive from their process id, and the
one place that opens a domain with its configuration (:func:`open_domain`, shared by
:class:`~buvc.comms.dds.DdsTransport` and the ROS 2 nodes of :mod:`buvc.ros2`).
Configuration is applied with :class:`cyclonedds.domain.Domain`, never through
``CYCLONEDDS_URI``, so it affects only this process's domain and is not inherited by
child processes.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from types import MappingProxyType
from typing import Any

__all__ = [
    "CONFIGS",
    "LOCAL_PARTICIPANTS",
    "MAX_DOMAIN_ID",
    "check_domain_id",
    "config_xml",
    "open_domain",
    "pid_domain_id",
    "secure_config_xml",
]

#: Built-in configurations, by name (files next to this module).
CONFIGS: Mapping[str, str] = MappingProxyType(
    {"local": "cyclonedds-local.xml", "robots": "cyclonedds-robots.xml"}
)

#: Largest domain id whose RTPS ports (7400 + 250 * id + 11 + 2 * index, participant
#: indices up to 119 as in cyclonedds-local.xml) fit below 65536.
MAX_DOMAIN_ID = 231

#: Participants one domain can hold on one machine with the ``local`` configuration: the
#: participant indices 0..119 of cyclonedds-local.xml (``buvc swarm --local``: a world
#: and at most 119 agents).
LOCAL_PARTICIPANTS = 120

# A configuration with nothing but a domain, to which <Security> is added (Cyclone's
# defaults otherwise).
_EMPTY_CONFIG = '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"></Domain></CycloneDDS>'


def config_xml(config: str | os.PathLike[str] | None) -> str | None:
    """The Cyclone configuration text for ``config``.

    Parameters
    ----------
    config
        ``"local"`` or ``"robots"`` (the files shipped with buvc), a path to an XML file,
        an XML string (starting with ``<``), or ``None`` for Cyclone's own defaults (which
        honour ``CYCLONEDDS_URI``).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the text is not ASCII (the Cyclone Python binding passes it as ASCII).
    """
    if config is None:
        return None
    if isinstance(config, str) and config.lstrip().startswith("<"):
        text = config
    else:
        name = CONFIGS.get(str(config))
        path = Path(str(files(__package__ or "buvc.comms") / name)) if name else Path(config)
        if not path.is_file():
            raise FileNotFoundError(
                f"Cyclone DDS config {str(config)!r} is neither {sorted(CONFIGS)} nor a file"
            )
        text = path.read_text(encoding="utf-8")
    if not text.isascii():
        raise ValueError("Cyclone DDS configuration must be ASCII (check comments)")
    return text


def pid_domain_id(pid: int | None = None, low: int = 120, high: int = MAX_DOMAIN_ID) -> int:
    """A domain id in ``[low, high]`` derived from a process id (default: this process).

    Parallel test runs on one machine then use different domains and do not hear each
    other. The default range stays clear of the low ids people use for ROS 2.

    >>> pid_domain_id(1000, low=120, high=219)
    120
    """
    pid = os.getpid() if pid is None else pid
    return low + pid % (high - low + 1)


def check_domain_id(domain_id: int) -> int:
    if int(domain_id) != domain_id or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ValueError(f"domain_id must be an integer in [0, {MAX_DOMAIN_ID}], got {domain_id!r}")
    return int(domain_id)


def secure_config_xml(
    xml: str | None, keystore: str | os.PathLike[str], enclave: str, domain_id: int
) -> str:
    """``xml`` (``None``: Cyclone's defaults) with the DDS Security of ``enclave`` of
    ``keystore`` (:mod:`buvc.comms.security`), for a participant in ``domain_id``.

    Raises
    ------
    ValueError
        If ``domain_id`` is beyond what the access-control plugin accepts.
    ~buvc.comms.security.SecurityError
        If the keystore is incomplete or the security plugins are missing.
    """
    from .security import MAX_SECURE_DOMAIN, with_security

    if check_domain_id(domain_id) > MAX_SECURE_DOMAIN:
        raise ValueError(f"a secure domain id must be in [0, {MAX_SECURE_DOMAIN}], got {domain_id}")
    return with_security(xml or _EMPTY_CONFIG, keystore, enclave)


def open_domain(domain_id: int, xml: str | None) -> Any:
    """Create this process's domain ``domain_id`` with configuration ``xml``.

    Returns ``None`` if ``xml`` is ``None`` or the domain is already open in this process
    (the first configuration then stays in force). Shared by every DDS participant of
    buvc (this transport and the ROS 2 nodes of :mod:`buvc.ros2`).
    """
    check_domain_id(domain_id)
    if xml is None:
        return None
    from cyclonedds.core import DDSException
    from cyclonedds.domain import Domain

    try:
        return Domain(domain_id, xml)
    except DDSException as exc:
        if exc.code == DDSException.DDS_RETCODE_PRECONDITION_NOT_MET:
            return None
        raise
