"""The paper's report: its printed values (`_paper`) and the terminal tables and design JSON
(`_report`)."""
