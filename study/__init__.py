"""This project's own studies: which runs it made, what they found, how its shipped models were made.

Scripts beside their data, run from the checkout's root (``python -m study.holdout``, ``python -m study.scale``,
``python study/verdicts/run.py``); not part of the installed package, which never imports them.
"""
