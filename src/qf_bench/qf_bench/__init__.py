"""The qf benchmark suite behind ``make bench`` / ``tools/bench.py``.

A package of its own, apart from the bring-up: it starts runs as a user does
(``tools/run_mission.py`` per layout and fleet size, in subprocesses), an rclpy
ping-pong between two processes, and reads ``/proc`` of the processes it
started; :mod:`.chaos` draws the seeded fault schedules of the chaos run. The
bring-up uses only :func:`.maths.fly` (``--clock auto`` measures the machine).
The numerics are pure modules with their own unit tests:

* :mod:`.stats`: statistics of stamps (rates, missed periods, jitter, latency
  pairing, sequence losses);
* :mod:`.report`: the text table and ``docs/performance.md`` with its figure;

and the parts that touch the machine:

* :mod:`.bags`: a run's bag read into those statistics;
* :mod:`.procs`: CPU and memory of a run's processes from ``/proc``;
* :mod:`.pingpong`: the bare rclpy baseline of the control path;
* :mod:`.suite`: the plan of runs, running them, the result (``bench.json``).
"""
