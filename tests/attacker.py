"""An attacker on the team's DDS domain, for issue 21's regression tests (a subprocess).

``python tests/attacker.py JSON`` with a JSON object:

- ``domain``, ``seconds`` (how long it runs, at most 60), ``config`` (default
  ``"local"``);
- ``states``: ``{"topic": DDS topic, "ids": [...], "position": [x, y], "radius": r,
  "uncertainty": lam, "seq": s, "rate": Hz}``: forged ``RobotState`` s for every id, at
  a fixed place, stamped with the wall clock (as ``buvc agent --ros`` stamps), at
  ``rate`` Hz; with ``"after": true`` only once a genuine state of every id was read
  (an attacker who comes after the robots);
- ``ratchet``: ``{"topic": pose topic, "id": i, "lead": s, "dt": dt, "rate": Hz}``:
  poses for robot ``i`` that copy its genuine pose but run its clock ahead by ``lead``
  seconds more at each one (seq and stamp agreeing, as a world's do);
- ``first_pose``: ``{"topic": pose topic, "ids": [...], "seq": s, "dt": dt, "rate": Hz}``:
  poses with seq ``s`` (stamp ``s dt``) at the robots' places, sent from the start
  (before the world's first pose).

It prints one JSON line ``{"sent": N}``.
"""

import json
import sys
import time


def main(spec: dict) -> dict:
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.internal import InvalidSample
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from buvc.comms.dds import DEFAULT_QOS, config_xml
    from buvc.comms.messages import idl_types

    domain = Domain(spec["domain"], config_xml(spec.get("config", "local")))
    participant = DomainParticipant(spec["domain"])
    types = idl_types()
    topics: dict[str, Topic] = {}

    def topic(name: str, kind: str) -> Topic:
        if name not in topics:
            topics[name] = Topic(participant, name, types[kind])
        return topics[name]

    jobs = []  # (period, next time, action)
    sent = 0
    if "states" in spec:
        st = spec["states"]
        w = DataWriter(participant, topic(st["topic"], "state"), qos=DEFAULT_QOS["state"].qos())
        heard: set[int] = set()
        listen = (
            DataReader(participant, topic(st["topic"], "state"), qos=DEFAULT_QOS["state"].qos())
            if st.get("after")
            else None
        )

        def forge_states(w=w, st=st) -> int:
            if listen is not None and not heard >= set(st["ids"]):
                heard.update(s.id for s in listen.take(N=256) if not isinstance(s, InvalidSample))
                return 0
            for i in st["ids"]:
                w.write(
                    types["state"](
                        id=i,
                        position=list(st["position"]),
                        velocity=[0.0, 0.0],
                        radius=st["radius"],
                        uncertainty=st["uncertainty"],
                        seq=st["seq"],
                        stamp=time.time(),
                    )
                )
            return len(st["ids"])

        jobs.append([1.0 / st["rate"], forge_states])
    if "first_pose" in spec or "ratchet" in spec:
        fp = spec.get("first_pose") or spec["ratchet"]
        pose_topic = topic(fp["topic"], "pose")
        pw = DataWriter(participant, pose_topic, qos=DEFAULT_QOS["pose"].qos())
    if "first_pose" in spec:
        fp = spec["first_pose"]

        def forge_first(fp=fp) -> int:
            for i, (x, y) in zip(fp["ids"], fp["positions"], strict=True):
                pw.write(
                    types["pose"](
                        id=i,
                        position=[x, y],
                        heading=0.0,
                        stamp=fp["seq"] * fp["dt"],
                        seq=fp["seq"],
                        velocity=[0.0, 0.0],
                    )
                )
            return len(fp["ids"])

        jobs.append([1.0 / fp["rate"], forge_first])
    if "ratchet" in spec:
        rc = spec["ratchet"]
        reader = DataReader(participant, pose_topic, qos=DEFAULT_QOS["pose"].qos())
        steps = max(int(round(rc["lead"] / rc["dt"])), 1)
        last = {"pose": None, "seq": None}

        def forge_ratchet(rc=rc) -> int:
            for s in reader.take(N=256):
                if not isinstance(s, InvalidSample) and s.id == rc["id"]:
                    if last["seq"] is None:
                        last["seq"] = s.seq
                    last["pose"] = s
            p = last["pose"]
            if p is None:
                return 0
            last["seq"] = (last["seq"] + steps) % 2**32
            seq = last["seq"]
            pw.write(
                types["pose"](
                    id=p.id,
                    position=list(p.position),
                    heading=p.heading,
                    stamp=seq * rc["dt"],
                    seq=seq,
                    velocity=[0.0, 0.0],
                )
            )
            return 1

        jobs.append([1.0 / rc["rate"], forge_ratchet])
    end = time.monotonic() + min(float(spec.get("seconds", 5.0)), 60.0)
    due = [time.monotonic()] * len(jobs)
    while time.monotonic() < end:
        now = time.monotonic()
        for k, (period, job) in enumerate(jobs):
            if now >= due[k]:
                due[k] = now + period
                sent += job()
        time.sleep(0.002)
    del domain
    return {"sent": sent}


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))), flush=True)
