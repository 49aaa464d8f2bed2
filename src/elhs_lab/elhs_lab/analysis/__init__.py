"""Analysis of recorded runs: :class:`.run.Run` (one bag and its stats), the metrics and
checks (:mod:`.analyze`), figures and plots, the HTML report, rerun/verify, the latency
breakdown, run summaries, stalls and RT throttling; ``elhs-analyze`` (:mod:`.cli`).
"""
