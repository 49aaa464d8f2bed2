"""The paper's experiments and the comparison: experiment definitions and gain sets
(:mod:`.experiments`), tuning (:mod:`.tuning`), Table 4 and the envelope
(:mod:`.compare`, :mod:`.robustness`), on the dask engine (:mod:`.parallel`).
"""
