"""Reproducing a paper: run its registered studies (:mod:`.driver`), read their datasets as
evidence (:mod:`.report_data`) and write the report (:mod:`.report`); ``macroswarm reproduce``
(:mod:`.cli`). Each paper sits in a folder of its own (:mod:`.lmcs2025`).
"""
