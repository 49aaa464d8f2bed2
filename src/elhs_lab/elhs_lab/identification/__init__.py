"""Identification of the plant from bags: the result type (:mod:`.result`), the data
checks (:mod:`.data`), the model and its simulation-error fit (:mod:`.model`,
:mod:`.fit`, ``elhs-identify``), the report, and synthetic data (:mod:`.synth`).
"""
