"""Analysis of recorded qf runs (paper, Section 4), without ROS.

* :mod:`qf_analysis.loading` reads a bag into :class:`qf_analysis.data.RunData`; it is
  the only module that knows message fields.
* The metrics are pure functions on arrays, one module per concern:
  :mod:`~qf_analysis.step_response`, :mod:`~qf_analysis.formation_error`,
  :mod:`~qf_analysis.effort`, :mod:`~qf_analysis.separation`,
  :mod:`~qf_analysis.failover`; :mod:`~qf_analysis.legs` finds legs and phases and
  :mod:`~qf_analysis.metrics` applies everything to a run (``metrics.json``).
* :mod:`~qf_analysis.figures` draws the paper's Figs. 8-14 and the failover timeline,
  :mod:`~qf_analysis.report` writes ``report.md`` and ``metrics.json``, and
  :mod:`~qf_analysis.summary` is the short run summary of ``tools/run_mission.py``.
"""
