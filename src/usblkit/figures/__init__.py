"""Matplotlib figures of usblkit (the paper's figures and a few more).

Figures are built on :class:`matplotlib.figure.Figure` objects without pyplot, so they work
under any backend, from threads, and never open a window. The numeric models never import this
package (an import-linter contract); the CLI and the report do.
"""
