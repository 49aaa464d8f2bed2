"""ROS-free lab tooling of the elhs bench suite, one subpackage per data type:

* :mod:`elhs_lab.bags`: rosbag2/MCAP bags (reading, writing, recovery), the columnar
  table of a bag, the nodes' run stats;
* :mod:`elhs_lab.analysis`: :class:`~elhs_lab.analysis.run.Run` and what is computed
  from it (metrics, checks, figures, the HTML report, rerun/verify, latency, summaries);
* :mod:`elhs_lab.identification`: the plant identified from bags;
* :mod:`elhs_lab.comparison`: the paper's experiments, tuning, Table 4 and the
  robustness envelope, on the dask engine;
* :mod:`elhs_lab.perf`: measurement (``make bench``'s core part and its page).

:mod:`elhs_lab.cli` is the offline CLI (``python -m elhs_lab.cli``). Nothing here
imports rclpy.
"""
