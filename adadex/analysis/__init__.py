"""adadex.analysis: results/ -> paper-shaped tables and figures (`make tables`; see docs/tables.md).

aggregate: read runs, cells (mean ± sample std over seeds), missing/failed reports.
tables: Markdown/LaTeX tables I-V and the CLI. figures: PNGs. paper: the paper's numbers.
"""
