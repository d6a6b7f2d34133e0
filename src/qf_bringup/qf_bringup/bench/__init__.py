"""The qf benchmark suite behind ``make bench`` / ``tools/bench.py``.

It lives in ``qf_bringup`` because it starts runs (``tools/run_mission.py`` per
layout and fleet size) and an rclpy ping-pong between two processes, and reads
``/proc`` of the processes it started; ``qf_analysis`` is a pure core without
rclpy. The numerics are pure modules with their own unit tests:

* :mod:`.stats`: statistics of stamps (rates, missed periods, jitter, latency
  pairing, sequence losses);
* :mod:`.report`: the text table and ``docs/performance.md`` with its figure;

and the parts that touch the machine:

* :mod:`.bags`: a run's bag read into those statistics;
* :mod:`.procs`: CPU and memory of a run's processes from ``/proc``;
* :mod:`.pingpong`: the bare rclpy baseline of the control path;
* :mod:`.suite`: the plan of runs, running them, the result (``bench.json``).
"""
