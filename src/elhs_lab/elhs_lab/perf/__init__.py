"""Measurement: the core benchmark of ``make bench`` (:mod:`.benchmarks`), its page
(:mod:`.page`) and the identification's figures of merit (:mod:`.identification`).
"""
