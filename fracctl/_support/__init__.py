"""Infrastructure shared by every part of fracctl (private: no compatibility promise).

``validate`` (validators whose messages name the value and the rule), ``io`` (atomic file
output, append-only JSON-lines logs, size-limited input), ``records`` (typed JSON-lines
records), ``limits`` (resource limits checked up front), ``progress`` (progress reports),
``interrupt`` (Ctrl-C handling that saves as it stops), ``lifetime`` (children that die with
their parent), ``display`` (``repr`` and notebook tables of results), ``lazy`` (lazy
re-exports of a package's public names).
"""
