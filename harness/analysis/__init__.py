"""Reading results and saying what they show: the table (:mod:`~harness.analysis.load`), the
paper's rules (:mod:`~harness.analysis.rules`), the tests (:mod:`~harness.analysis.significance`),
the findings, the report and figures, the advisor and the study.

Layer 9: imports everything below it; the advisor runs the pipeline on a user's images.
"""
