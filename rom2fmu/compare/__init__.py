"""Validation of ROMs: the paper's cap error metrics against 3D (or another ROM) and reports.

Read a reference (``reference.read_reference``) and a result (``results.read_results``),
pair their caps (``caps.match_caps``), compute the metrics (``metrics``) and write the report
(``report.write_report``); ``comparison.compare_files`` does the reading and pairing in one call.
"""
from rom2fmu.compare.comparison import Comparison, compare_files, compare_waveforms

__all__ = ["Comparison", "compare_files", "compare_waveforms"]
