"""The report: run folders -> one tidy frame (`frame.load_results`) -> the paper's tables with
ours beside them, IQM aggregates, learning curves, Figures 8-9, the maze2d heat map ->
REPORT.md and REPORT.pdf (`build.build_report`; `lwail report` on the command line)."""
