"""The world process's lock-step loop over a transport (``buvc world``).

Each step the world publishes the poses, collects the commands (validated, never an
older step's) and advances (:class:`~buvc.runtime.world.World`); :func:`serve_world`
runs that until the run is over, then tells every agent to stop.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable

from ..comms.messages import ALL_ROBOTS, Command, Control
from .swarm import step_of


def serve_world(
    world,
    transport,
    kills: Iterable[tuple[int, float]] = (),
    *,
    agents: int | None = None,
    cmd_timeout: float = 1.0,
    resend: float = 0.2,
    startup_timeout: float = 60.0,
    progress=None,
    parent_pid: int | None = None,
) -> bool:
    """Run a :class:`~buvc.runtime.world.World` in lock-step with agents over ``transport``.

    Each step: send ``Control("kill")`` to robots whose crash is due, publish the poses,
    and wait until every live robot's command for this step has arrived or
    ``cmd_timeout`` seconds have passed (poses are re-sent every ``resend`` s to robots
    that have not answered, since poses and commands are best effort). Every command is
    checked first (:func:`buvc.runtime.validate.check_command`): a rejected one is
    counted in ``world.rejected`` and the robot waits for a valid one. A failing DDS call
    is counted (``dds_error``) and the step goes on. At the end it sends
    ``Control("kill")`` to every agent. Returns ``False`` if the agents were not all
    discovered within ``startup_timeout`` (then nothing ran).
    """
    from cyclonedds.core import DDSException

    from ..comms.transport import TransportError
    from .validate import Limits, check_command

    dt = world.scenario.controller.dt
    limits = Limits.from_scenario(world.scenario, joiners=world.n - world.scenario.robots.n)
    rejected = world.rejected
    due: dict[int, list[int]] = {}
    for i, t in kills:
        due.setdefault(step_of(t, dt), []).append(int(i))
    count = world.n if agents is None else agents

    def call(fn, *args):
        try:
            return fn(*args)
        except (DDSException, TransportError):
            rejected.add("dds_error")
            return None

    if count and not call(transport.wait_for_peers, count, startup_timeout, ("pose", "cmd")):
        return False
    while not world.done:
        if parent_pid is not None and os.getppid() != parent_pid:
            break
        world.begin_step()
        for i in due.get(world.step, ()):
            call(transport.publish, Control("kill", i, world.time))
            world.note_kill(i)
            world.events.append(f"k={world.step}: robot {i} sent kill")
        poses = {p.id: p for p in world.poses()}
        for p in poses.values():
            call(transport.publish, p)
        # Lost robots get poses too (one that comes back is readmitted), but the step
        # does not wait for them.
        awaited = set(world.expected)
        got: dict[int, Command] = {}
        start = time.monotonic()
        resend_at = start + resend
        while not awaited <= set(got) and (now := time.monotonic()) < start + cmd_timeout:
            if call(transport.wait, max(min(resend_at, start + cmd_timeout) - now, 0.0)):
                for msg in call(transport.poll) or ():
                    if not isinstance(msg, Command):
                        continue
                    if msg.id not in poses or msg.id in got:
                        continue  # not expected now, or answered already
                    if msg.seq != world.step:  # late answers are normal; never replayed
                        rejected.add("seq_jump" if msg.seq > world.step else None)
                        continue
                    reason = check_command(msg, limits, world.time)
                    rejected.add(reason)
                    if reason is None:
                        got[msg.id] = msg
            if time.monotonic() >= resend_at:
                for i in awaited - set(got):
                    call(transport.publish, poses[i])
                resend_at += resend
        world.finish_step(got)
        if progress is not None:
            progress(world)
    call(transport.publish, Control("kill", ALL_ROBOTS, world.time))
    return True
