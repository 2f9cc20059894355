"""The report: run folders -> one tidy frame (`frame`) -> the paper's cells each run fills
(`cells`) -> tables and a verdict per claim (`tables`, `stats`, `verdicts`) -> sections
(`sections`) -> REPORT.md and a typeset REPORT.pdf (`document`, `typeset`), figures and the
scores as CSV (`export`); `build.build_report`, `lwail report` on the command line."""
