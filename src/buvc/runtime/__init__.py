"""The coverage application on top of the message layer (:mod:`buvc.comms`).

- :mod:`buvc.runtime.agent`: one robot's pure step and its serving loop;
- :mod:`buvc.runtime.world`: the world process (physics, poses, the run's record);
- :mod:`buvc.runtime.inmemory`: a whole distributed run in one process, in lock-step;
- :mod:`buvc.runtime.swarm`: a world and one agent process per robot over Cyclone DDS.
"""
