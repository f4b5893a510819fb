"""A bounded DDS participant for the security and attack tests (run as a subprocess).

``python tests/dds_probe.py JSON`` with a JSON object:

- ``domain``, ``namespace``, ``seconds`` (how long it runs, at most 30);
- ``keystore`` + ``enclave`` (optional): the DDS Security identity to use;
- ``listen``: DDS topic names to read; the samples received are counted by ``stamp``
  (each sender in a test uses its own stamp);
- ``send``: ``[[dds_topic, message_topic, {fields}], ...]`` written every 50 ms;
- ``race``: ``[[pose_topic, cmd_topic, {fields}], ...]``: answer every pose of robot
  ``fields["id"]`` at once with a command of these fields (racing the real agent);
- ``interval``: seconds between writes (default 0.05).

It prints one JSON line: ``{"created": {...}, "received": {...}, "sent": N}`` where
``created`` says for each topic whether its reader or writer could be created (a secure
participant is refused one its permissions do not grant).
"""

import json
import sys
import time


def main(spec: dict) -> dict:
    from cyclonedds.core import DDSException
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.internal import InvalidSample
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from buvc.comms.dds import DEFAULT_QOS, config_xml
    from buvc.comms.messages import TOPICS, idl_types

    xml = config_xml("local")
    if spec.get("keystore"):
        from buvc.comms.security import with_security

        xml = with_security(xml, spec["keystore"], spec["enclave"])
    domain = Domain(spec["domain"], xml)
    participant = DomainParticipant(spec["domain"])
    types = idl_types()
    created, readers, writers = {}, {}, []

    def topic_of(dds_name: str, kind: str):
        return Topic(participant, dds_name, types[kind])

    for dds_name in spec.get("listen", []):
        kind = dds_name.rsplit("/", 1)[1]
        try:
            readers[dds_name] = DataReader(
                participant, topic_of(dds_name, kind), qos=DEFAULT_QOS[kind].qos()
            )
            created["read " + dds_name] = True
        except DDSException:
            created["read " + dds_name] = False
    for dds_name, kind, fields in spec.get("send", []):
        try:
            w = DataWriter(participant, topic_of(dds_name, kind), qos=DEFAULT_QOS[kind].qos())
            created["write " + dds_name] = True
        except DDSException:
            created["write " + dds_name] = False
            continue
        sample = types[kind](**{k: v for k, v in fields.items()})
        writers.append((w, sample, TOPICS[kind]))
    racers = []
    for pose_name, cmd_name, fields in spec.get("race", []):
        pose_reader = DataReader(
            participant, topic_of(pose_name, "pose"), qos=DEFAULT_QOS["pose"].qos()
        )
        w = DataWriter(participant, topic_of(cmd_name, "cmd"), qos=DEFAULT_QOS["cmd"].qos())
        racers.append((pose_reader, w, fields))
    received: dict[str, dict[str, int]] = {name: {} for name in readers}
    sent = 0
    end = time.monotonic() + min(float(spec.get("seconds", 3.0)), 30.0)
    interval = float(spec.get("interval", 0.05))
    next_send = time.monotonic()
    while time.monotonic() < end:
        if time.monotonic() >= next_send:
            next_send += interval
            for w, sample, _ in writers:
                try:
                    w.write(sample)
                    sent += 1
                except DDSException:
                    pass
        for pose_reader, w, fields in racers:
            for s in pose_reader.take(N=256):
                if not isinstance(s, InvalidSample) and s.id == fields["id"]:
                    w.write(types["cmd"](**{**fields, "seq": s.seq, "stamp": s.stamp}))
                    sent += 1
        for name, r in readers.items():
            for s in r.take(N=256):
                if not isinstance(s, InvalidSample):  # count by stamp: who sent it
                    key = repr(s.stamp)
                    received[name][key] = received[name].get(key, 0) + 1
        time.sleep(0.005)
    del domain
    return {"created": created, "received": received, "sent": sent}


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))), flush=True)
